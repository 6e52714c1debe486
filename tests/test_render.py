"""Pictures: `render.frame` on injected states, the GIF writer, and the render CLI (no training)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import jaxmarl_pe
from jaxmarl_pe.cli import ExitStatus
from jaxmarl_pe.envs import MAX_STEPS, SCENARIOS, State
from jaxmarl_pe.render import cli, entity_colours, frame, message_lines, to_pixels, write_gif
from jaxmarl_pe.render.draw import AGENT_ALPHA, FRAME_MS, HOLD_MS
from jaxmarl_pe.render.episodes import episode_frames

SIZE = 200


def _state(env, seed=0):
    """One env's State built in numpy (no jax dispatch): random positions, silent, step 0, goal/key 0."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-0.9, 0.9, (env.num_entities, 2))
    goal = np.zeros(2, np.int32) if env.name == "simple_reference" else np.int32(0)
    return State(
        p_pos=pos,
        p_vel=np.zeros_like(pos),
        c=np.zeros((env.num_agents, env.dim_c)),
        step=np.int32(0),
        goal=goal,
        key=np.int32(0),
    )


def _far_apart(env, state, agent_xy):
    """Put entity 0 at agent_xy and every other entity far off-screen, so nothing overlaps it."""
    pos = np.full_like(state.p_pos, 5.0)
    pos[0] = agent_xy
    return state.replace(p_pos=pos)


def _blend(rgb):
    """Expected pixel of an agent (alpha 0.5) over the white background."""
    return np.rint(AGENT_ALPHA * np.rint(255 * rgb) + (1 - AGENT_ALPHA) * 255)


def test_to_pixels_maps_the_camera_square():
    np.testing.assert_allclose(to_pixels([[0.5, 0.0], [-1.0, 1.0], [1.0, -1.0]], 400), [[300, 200], [0, 0], [400, 400]])


@pytest.mark.parametrize("name", sorted(SCENARIOS))  # every registered scenario declares its style
def test_every_scenario_draws(name):
    env = jaxmarl_pe.make(name)
    img = frame(env, _state(env), size=SIZE)
    assert img.shape == (SIZE, SIZE, 3) and img.dtype == np.uint8
    assert entity_colours(env, _state(env)).shape == (env.num_entities, 3)
    assert (img != 255).any()


def test_an_agent_at_half_zero_has_its_colour_at_the_expected_pixel():
    env = jaxmarl_pe.make("simple_spread")
    state = _far_apart(env, _state(env), (0.5, 0.0))
    img = frame(env, state, size=400, messages=(), step=0)
    want = _blend(entity_colours(env, state)[0])
    np.testing.assert_allclose(img[200, 300], want, atol=1)  # row = y, column = x
    radius = 0.15 * 400 / 2
    np.testing.assert_allclose(img[200, int(300 + radius - 3)], want, atol=1)  # inside the disc
    np.testing.assert_array_equal(img[200, int(300 + radius + 3)], [255, 255, 255])  # just outside
    np.testing.assert_array_equal(img[200, 100], [255, 255, 255])  # the mirror position is empty


def test_a_landmark_is_opaque_and_an_agent_over_it_blends():
    env = jaxmarl_pe.make("simple")
    state = _state(env).replace(p_pos=np.array([[5.0, 5.0], [-0.5, 0.5]]))
    img = frame(env, state, size=400, messages=(), step=0)
    landmark = np.rint(255 * entity_colours(env, state)[1])
    np.testing.assert_allclose(img[100, 100], landmark, atol=1)
    over = frame(env, state.replace(p_pos=np.array([[-0.5, 0.5], [-0.5, 0.5]])), size=400, messages=(), step=0)
    agent = np.rint(255 * entity_colours(env, state)[0])
    np.testing.assert_allclose(over[100, 100], np.rint(0.5 * agent + 0.5 * landmark), atol=1)


def test_frames_change_when_entities_move():
    env = jaxmarl_pe.make("simple_tag")
    state = _state(env)
    before = frame(env, state, size=SIZE, step=3)
    shifted = state.p_pos + 0.3 * (np.arange(env.num_entities) == 0)[:, None]
    moved = frame(env, state.replace(p_pos=shifted), size=SIZE, step=3)
    assert (before != moved).any(axis=-1).sum() > 50
    np.testing.assert_array_equal(before, frame(env, state, size=SIZE, step=3))  # deterministic


def test_speaker_listener_draws_the_speakers_message():
    env = jaxmarl_pe.make("simple_speaker_listener")
    state = _far_apart(env, _state(env), (0.5, 0.0))
    silent = frame(env, state, size=SIZE, step=0)
    said = state.replace(c=np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]))
    assert message_lines(env, state) == ["speaker_0 says _"]
    assert message_lines(env, said) == ["speaker_0 says B [0.00 1.00 0.00]"]
    talking = frame(env, said, size=SIZE, step=0)
    top = slice(0, SIZE // 10)
    assert (talking[top] != silent[top]).any()  # the message is in the top band
    green = np.rint(255 * (0.15 + 0.5 * np.eye(3)[1]))
    assert (np.abs(talking[top].astype(int) - green).max(-1) <= 1).any()  # the swatch of landmark B's colour
    np.testing.assert_array_equal(talking[SIZE // 4 :], silent[SIZE // 4 :])


def test_crypto_lines_show_the_bits_goal_and_key():
    env = jaxmarl_pe.make("simple_crypto")
    state = _state(env).replace(goal=np.int32(1), key=np.int32(0), c=np.eye(4)[[0, 1, 1]])
    assert message_lines(env, state) == [
        "eve_0 says A [1.00 0.00 0.00 0.00]",
        "bob_0 says B [0.00 1.00 0.00 0.00]",
        "alice_0 says B [0.00 1.00 0.00 0.00]",
        "goal B, key A",
    ]


def test_the_step_is_drawn_bottom_right():
    env = jaxmarl_pe.make("simple_spread")
    state = _far_apart(env, _state(env), (0.0, 0.0))
    a, b = frame(env, state, size=SIZE, step=1), frame(env, state, size=SIZE, step=24)
    diff = (a != b).any(-1)
    rows, cols = np.nonzero(diff)
    assert diff.any() and rows.min() > SIZE * 0.8 and cols.min() > SIZE * 0.6


def test_a_batched_state_is_refused():
    env = jaxmarl_pe.make("simple")
    states = _state(env)
    states = states.replace(p_pos=np.stack([states.p_pos] * 2))
    with pytest.raises(ValueError, match="one env's state"):
        frame(env, states)


def test_gif_has_the_frame_count_and_size(tmp_path):
    env = jaxmarl_pe.make("simple_spread")
    state = _state(env)
    frames = [frame(env, state.replace(p_pos=state.p_pos + 0.02 * t, step=np.int32(t)), size=64) for t in range(7)]
    path = write_gif(np.stack(frames), tmp_path / "x.gif")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.gif"]  # no temporary left
    with Image.open(path) as gif:
        assert gif.n_frames == 7 and gif.size == (64, 64)


def test_episode_frames_make_a_gif_of_every_state(tmp_path):
    env = jaxmarl_pe.make("simple_speaker_listener")
    steps, episodes = MAX_STEPS + 1, 2
    one = _state(env)
    t = np.arange(steps)[:, None]
    states = State(
        p_pos=one.p_pos[None, None] + 0.01 * t[..., None, None] * np.ones((steps, episodes, 1, 1)),
        p_vel=np.zeros((steps, episodes, env.num_entities, 2)),
        c=np.zeros((steps, episodes, 2, 3)),
        step=np.broadcast_to(t, (steps, episodes)).astype(np.int32),
        goal=np.zeros((steps, episodes), int),
    )
    frames, durations = episode_frames(env, states, 48)
    assert frames.shape == (episodes * steps, 48, 48, 3) and len(durations) == episodes * steps
    assert durations[steps - 1] == HOLD_MS and durations[0] == FRAME_MS
    assert (frames[1] != frames[0]).any()  # the entities moved and the step changed
    with Image.open(write_gif(frames, tmp_path / "e.gif", durations)) as gif:
        assert gif.n_frames == episodes * steps and gif.size == (48, 48)


@pytest.mark.parametrize(
    "args,needle",
    [
        (["scenario=simple_spread", "colour=red"], "bad argument 'colour=red'"),
        (["scenario=simple_nope"], "scenario='simple_nope' is not valid; valid: ['ensemble_tag', 'simple', "),
        (["scenario=simple", "policy=greedy"], "valid: ['random', 'scripted']"),
        (["scenario=simple", "variant=openai"], "valid: ['paper', 'mpe2']"),
        (["scenario=simple", "episodes=0"], "episodes=0 is out of range; valid: 1..100"),
        (["scenario=simple", "size=big"], "size='big' is not an integer; valid: 32..2048"),
        (["scenario=simple", "out=x.png"], "out='x.png' must end in .gif"),
        (["scenario=simple", "out=/nonexistent/x.gif"], "does not exist"),
        (["scenario=simple", "actions=deterministic"], "actions= does not apply with scenario="),
        (["run=RUN", "policy=random"], "policy= does not apply with run="),
        (["run=/nonexistent"], "run='/nonexistent' is not a run directory"),
        (["run=RUN", "actions=greedy"], "valid: ['stochastic', 'deterministic', 'softmax']"),
        (["run=RUN", "scenario=simple"], "exactly one of run="),
        ([], "exactly one of run="),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(args, needle, tmp_path, monkeypatch, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text("{}")  # parse_args only looks for it
    monkeypatch.chdir(tmp_path)
    assert cli.main([a.replace("RUN", str(run)) for a in args]) == ExitStatus.BAD_INPUT == 2
    captured = capsys.readouterr()
    assert captured.out == "" and needle in captured.err and captured.err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["config.json", "run"]  # nothing written


def test_cli_module_exits_2_without_a_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "jaxmarl_pe.render", "scenario=simple_spred"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stdout == "" and list(tmp_path.iterdir()) == []
    assert proc.stderr.startswith("error: scenario='simple_spred' is not valid") and proc.stderr.count("\n") == 1
