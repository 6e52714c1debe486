"""Headless pictures of one environment state, drawn with pillow, and animated GIFs of them.

The picture follows openai's multiagent-particle-envs renderer (`multiagent/environment.py`, the paper's
environment): a camera of range 1 around the origin (the square [-1, 1]^2 fills the image, +y up), a white
background, every entity a disc of its radius `env.size` in its scenario's colour (the colours of each
scenario's `reset_world`, listed in `SCENARIO_COLOURS`), agents at alpha 0.5 and landmarks opaque. One
difference, so that agents stay visible: landmarks are drawn first and agents over them (openai draws the
entities in order, agents first, so world_comm's forests hid the agents inside them). Messages are written
top left as mpe2's renderer does ("speaker_0 says B", a letter per message index, "_" before the first
message), with the soft vector beside it; the episode step is written bottom right.

Nothing here is jitted: `frame` reads a concrete `State` (numpy or device arrays) on the host.
"""
from __future__ import annotations

import functools
import os
import pathlib

import numpy as np
from PIL import Image, ImageDraw, ImageFont

CAMERA_RANGE = 1.0  # the image shows [-CAMERA_RANGE, CAMERA_RANGE]^2 around the origin
AGENT_ALPHA = 0.5  # openai draws agents at alpha 0.5 over the white background
BACKGROUND = (255, 255, 255)
TEXT = (0, 0, 0)
LETTERS = "ABCDEFGHIJ"  # message index -> letter (dim_c <= 10 in every scenario)
FRAME_MS = 100  # one step of dt = 0.1 s in real time
HOLD_MS = 600  # an episode's last frame is held


def _grey(v):
    return np.array([v, v, v])


def _simple(env, state):
    return np.stack([_grey(0.25), np.array([0.75, 0.25, 0.25])])


def _speaker_listener(env, state):
    landmarks = 0.15 + 0.5 * np.eye(3)  # (.65,.15,.15), (.15,.65,.15), (.15,.15,.65)
    listener = landmarks[int(state.goal)] + 0.45  # the goal's colour, lightened (clipped to 1 when drawn)
    return np.concatenate([np.stack([_grey(0.25), listener]), landmarks])


def _spread(env, state):
    n = env.num_agents
    return np.concatenate([np.tile([0.35, 0.35, 0.85], (n, 1)), np.tile(_grey(0.25), (env.num_landmarks, 1))])


def _push(env, state):
    landmarks = 0.1 + 0.8 * np.eye(3)[1: env.num_landmarks + 1]
    good = 0.25 + 0.5 * np.eye(3)[int(state.goal) + 1]
    return np.concatenate([np.stack([np.array([0.75, 0.25, 0.25]), good]), landmarks])


def _adversary(env, state):
    n = env.num_landmarks
    landmarks = np.tile(_grey(0.15), (n, 1))
    landmarks[int(state.goal)] = [0.15, 0.65, 0.15]
    agents = np.concatenate([[[0.85, 0.35, 0.35]], np.tile([0.35, 0.35, 0.85], (n, 1))])
    return np.concatenate([agents, landmarks])


def _tag(env, state):
    a, g = env.num_adversaries, env.num_good
    return np.concatenate([np.tile([0.85, 0.35, 0.35], (a, 1)), np.tile([0.35, 0.85, 0.35], (g, 1)),
                           np.tile(_grey(0.25), (env.num_landmarks, 1))])


def _ensemble_tag(env, state):
    # predators red and prey green, as simple_tag draws them (in this scenario the prey is the adversary team)
    return np.concatenate([np.tile([0.35, 0.85, 0.35], (env.num_prey, 1)),
                           np.tile([0.85, 0.35, 0.35], (env.num_predators, 1)),
                           np.tile(_grey(0.25), (env.num_landmarks, 1))])


def _crypto(env, state):
    # openai: landmark colours are one-hot of length dim_c = 4; drawn here by their first 3 channels
    landmarks = np.eye(3)[: env.num_landmarks]
    bob = landmarks[int(state.goal)]  # Bob wears the goal colour
    return np.concatenate([np.stack([np.array([0.75, 0.25, 0.25]), bob, _grey(0.25)]), landmarks])


def _reference(env, state):
    landmarks = np.array([[0.75, 0.25, 0.25], [0.25, 0.75, 0.25], [0.25, 0.25, 0.75]])
    goal = np.asarray(state.goal)
    agents = landmarks[goal[::-1]]  # agent 1-i wears the colour of goal_b(i)
    return np.concatenate([agents, landmarks])


def _world_comm(env, state):
    a, g = env.num_adversaries, env.num_good
    adversaries = np.tile([0.95, 0.45, 0.45], (a, 1))
    adversaries[0] -= 0.3  # the leader
    landmarks = np.concatenate([np.tile(_grey(0.25), (env.num_obstacles, 1)),
                                np.tile([0.15, 0.15, 0.65], (env.num_food, 1)),
                                np.tile([0.6, 0.9, 0.6], (env.num_forests, 1))])
    return np.concatenate([adversaries, np.tile([0.45, 0.95, 0.45], (g, 1)), landmarks])


# scenario name -> (env, state) -> [num_entities, 3] RGB in [0, 1] (values above 1 are clipped when drawn)
SCENARIO_COLOURS = {
    "simple": _simple, "simple_speaker_listener": _speaker_listener, "simple_spread": _spread,
    "simple_push": _push, "simple_adversary": _adversary, "simple_tag": _tag, "simple_crypto": _crypto,
    "simple_reference": _reference, "simple_world_comm": _world_comm, "ensemble_tag": _ensemble_tag,
}


def entity_colours(env, state) -> np.ndarray:
    """MPE's colours of every entity (agents, then landmarks). state: one env's State -> [num_entities, 3] in [0, 1]."""
    if env.name not in SCENARIO_COLOURS:
        raise ValueError(f"no colours for scenario {env.name!r}; known: {sorted(SCENARIO_COLOURS)}")
    return np.clip(np.asarray(SCENARIO_COLOURS[env.name](env, state), float), 0.0, 1.0)


def to_pixels(xy, size: int) -> np.ndarray:
    """World coordinates [..., 2] -> pixel coordinates [..., 2] (column, row) of a size x size image.

    The camera shows [-1, 1]^2: x = -1 is the left edge (column 0), x = 1 the right edge (column size),
    y = 1 the top row; e.g. (0.5, 0) at size 400 is pixel (300, 200).
    """
    xy = np.asarray(xy, float)
    scale = size / (2 * CAMERA_RANGE)
    return np.stack([(xy[..., 0] + CAMERA_RANGE) * scale, (CAMERA_RANGE - xy[..., 1]) * scale], -1)


def message_lines(env, state) -> list[str]:
    """What every speaking agent says: "<agent> says <letter> [soft vector]" per non-silent agent,
    "_" before it has spoken (state.c all zero); simple_crypto adds the goal and key letters."""
    c = np.asarray(state.c, float)  # [num_agents, dim_c]
    lines = []
    for i, agent in enumerate(env.agents):
        if env.silent[i]:
            continue
        msg = c[i]
        if not np.any(msg):
            lines.append(f"{agent} says _")
            continue
        values = " ".join(f"{v:.2f}" for v in msg)
        lines.append(f"{agent} says {LETTERS[int(np.argmax(msg))]} [{values}]")
    if env.name == "simple_crypto":
        lines.append(f"goal {LETTERS[int(state.goal)]}, key {LETTERS[int(state.key)]}")
    return lines


@functools.lru_cache(maxsize=8)
def _font(px: int):
    return ImageFont.load_default(size=px)


def _disc(draw, centre, radius, rgba):
    x, y = centre
    draw.ellipse([x - radius, y - radius, x + radius, y + radius], fill=rgba)


def _speaker_swatch(env, state, draw, xy, px):
    """simple_speaker_listener: a square in the colour the speaker's message points to (its soft mix
    of the landmark colours), so that a right message matches the listener's colour."""
    msg = np.asarray(state.c, float)[0]
    if not np.any(msg):
        return
    mix = (msg / msg.sum()) @ entity_colours(env, state)[2:]
    draw.rectangle([xy[0], xy[1], xy[0] + px, xy[1] + px], fill=tuple(int(round(255 * v)) for v in mix),
                   outline=TEXT)


def frame(env, state, *, size: int = 400, messages=None, step=None) -> np.ndarray:
    """Draw one environment's state as an RGB picture.

    env: the MPEEnv the state belongs to; state: one env's State (no batch axis): p_pos [num_entities, 2]
    (agents, then landmarks), c [num_agents, dim_c], step [] (and goal/key where the scenario has them).
    size: side of the square image in pixels. messages: None writes the scenario's messages from state.c
    (`message_lines`), a sequence of strings writes those instead, () none. step: the episode step
    written bottom right; None reads state.step.
    Returns uint8 [size, size, 3].
    """
    pos = np.asarray(state.p_pos, float)
    if pos.shape != (env.num_entities, 2):
        raise ValueError(f"state.p_pos has shape {pos.shape}, expected ({env.num_entities}, 2): one env's state")
    colours = np.rint(255 * entity_colours(env, state)).astype(int)
    centres = to_pixels(pos, size)
    radii = np.asarray(env.size, float) * size / (2 * CAMERA_RANGE)
    image = Image.new("RGBA", (size, size), BACKGROUND + (255,))
    draw = ImageDraw.Draw(image)
    for e in range(env.num_agents, env.num_entities):
        _disc(draw, centres[e], radii[e], tuple(colours[e]) + (255,))
    alpha = int(round(255 * AGENT_ALPHA))
    for e in range(env.num_agents):
        layer = Image.new("RGBA", (size, size), (0, 0, 0, 0))
        _disc(ImageDraw.Draw(layer), centres[e], radii[e], tuple(colours[e]) + (alpha,))
        image = Image.alpha_composite(image, layer)
    draw = ImageDraw.Draw(image)
    px = max(8, size // 28)
    font = _font(px)
    lines = message_lines(env, state) if messages is None else list(messages)
    for k, line in enumerate(lines):
        draw.text((px // 2, px // 2 + k * (px + 2)), line, fill=TEXT, font=font)
    if messages is None and env.name == "simple_speaker_listener" and lines:
        width = draw.textlength(lines[0], font=font)
        _speaker_swatch(env, state, draw, (px // 2 + width + px // 2, px // 2), px)
    label = f"t = {int(np.asarray(state.step)) if step is None else int(step)}"
    width = draw.textlength(label, font=font)
    draw.text((size - width - px // 2, size - px - px // 2), label, fill=TEXT, font=font)
    return np.asarray(image.convert("RGB"))


def atomic_write(path, write) -> pathlib.Path:
    """Call write(tmp_path) on a temporary file beside `path`, then os.replace it onto `path`."""
    path = pathlib.Path(path)
    tmp = str(path.with_name(f".{path.name}.{os.getpid()}.tmp"))  # a plain file: the umask's permissions
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def write_gif(frames, path, durations_ms=None) -> pathlib.Path:
    """Write an animated, looping GIF atomically. frames: uint8 [T, H, W, 3]; durations_ms: [T] per-frame
    display times (default FRAME_MS each). Returns the path."""
    frames = np.asarray(frames, np.uint8)
    if frames.ndim != 4 or frames.shape[-1] != 3 or len(frames) == 0:
        raise ValueError(f"frames have shape {frames.shape}, expected [T >= 1, H, W, 3]")
    durations = [FRAME_MS] * len(frames) if durations_ms is None else [int(d) for d in durations_ms]
    images = [Image.fromarray(f) for f in frames]

    def save(tmp):
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0,
                       disposal=1)

    return atomic_write(path, save)


def write_png(image, path) -> pathlib.Path:
    """Write an RGB picture uint8 [H, W, 3] as a PNG, atomically. Returns the path."""
    return atomic_write(path, lambda tmp: Image.fromarray(np.asarray(image, np.uint8)).save(tmp, format="PNG"))
