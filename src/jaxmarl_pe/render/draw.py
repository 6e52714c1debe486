"""Headless pictures of one environment state, drawn with pillow, and animated GIFs of them.

The picture follows openai's multiagent-particle-envs renderer (`multiagent/environment.py`, the paper's
environment): a camera of range 1 around the origin (the square [-1, 1]^2 fills the image, +y up), a white
background, every entity a disc of its radius `env.size` in its scenario's colour (the colours of each
scenario's `reset_world`, which the scenario declares as plain data in `spec.style`, `envs.spec.Style`), agents
at alpha 0.5 and landmarks opaque. One difference, so that agents stay visible: landmarks are drawn first and
agents over them (openai draws the entities in order, agents first, so world_comm's forests hid the agents
inside them). Messages are written top left as mpe2's renderer does ("speaker_0 says B", a letter per message
index, "_" before the first message), with the soft vector beside it; the episode step is written bottom right.

Nothing here is jitted: `frame` reads a concrete `State` (numpy or device arrays) on the host.
"""

from __future__ import annotations

import functools
import pathlib

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from jaxmarl_pe.atomic import atomic_path
from jaxmarl_pe.envs.spec import LETTERS, Style

CAMERA_RANGE = 1.0  # the image shows [-CAMERA_RANGE, CAMERA_RANGE]^2 around the origin
AGENT_ALPHA = 0.5  # openai draws agents at alpha 0.5 over the white background
BACKGROUND = (255, 255, 255)
TEXT = (0, 0, 0)
FRAME_MS = 100  # one step of dt = 0.1 s in real time
HOLD_MS = 600  # an episode's last frame is held


def style(env) -> Style:
    """The drawing style `env`'s scenario declares (`env.spec.style`); ValueError naming the scenario without one."""
    if env.spec.style is None:
        raise ValueError(f"no colours for scenario {env.name!r}: its spec declares no style (envs.spec.Style)")
    return env.spec.style


def entity_colours(env, state) -> np.ndarray:
    """MPE's colours of every entity (agents, then landmarks). state: one env's State -> [num_entities, 3] in [0, 1]."""
    return np.clip(np.asarray(style(env).colours(env, state), float), 0.0, 1.0)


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
    "_" before it has spoken (state.c all zero), then the style's notes (simple_crypto: the goal and key letters)."""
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
    notes = style(env).notes
    return lines + (list(notes(env, state)) if notes is not None else [])


@functools.lru_cache(maxsize=8)
def _font(px: int):
    return ImageFont.load_default(size=px)


def _disc(draw, centre, radius, rgba):
    x, y = centre
    draw.ellipse([x - radius, y - radius, x + radius, y + radius], fill=rgba)


def _message_swatch(env, state, draw, xy, px):
    """A style with `swatch` (simple_speaker_listener): a square in the colour agent 0's message points to (its
    soft mix of the landmark colours), so that a right message matches the listener's colour."""
    msg = np.asarray(state.c, float)[0]
    if not np.any(msg):
        return
    mix = (msg / msg.sum()) @ entity_colours(env, state)[env.num_agents :]
    draw.rectangle([xy[0], xy[1], xy[0] + px, xy[1] + px], fill=tuple(int(round(255 * v)) for v in mix), outline=TEXT)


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
    if messages is None and style(env).swatch and lines:
        width = draw.textlength(lines[0], font=font)
        _message_swatch(env, state, draw, (px // 2 + width + px // 2, px // 2), px)
    label = f"t = {int(np.asarray(state.step)) if step is None else int(step)}"
    width = draw.textlength(label, font=font)
    draw.text((size - width - px // 2, size - px - px // 2), label, fill=TEXT, font=font)
    return np.asarray(image.convert("RGB"))


def write_gif(frames, path, durations_ms=None) -> pathlib.Path:
    """Write an animated, looping GIF atomically. frames: uint8 [T, H, W, 3]; durations_ms: [T] per-frame
    display times (default FRAME_MS each). Returns the path."""
    frames = np.asarray(frames, np.uint8)
    if frames.ndim != 4 or frames.shape[-1] != 3 or len(frames) == 0:
        raise ValueError(f"frames have shape {frames.shape}, expected [T >= 1, H, W, 3]")
    durations = [FRAME_MS] * len(frames) if durations_ms is None else [int(d) for d in durations_ms]
    images = [Image.fromarray(f) for f in frames]
    path = pathlib.Path(path)
    with atomic_path(path) as tmp:
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0, disposal=1
        )
    return path


def write_png(image, path) -> pathlib.Path:
    """Write an RGB picture uint8 [H, W, 3] as a PNG, atomically. Returns the path."""
    path = pathlib.Path(path)
    with atomic_path(path) as tmp:
        Image.fromarray(np.asarray(image, np.uint8)).save(tmp, format="PNG")
    return path
