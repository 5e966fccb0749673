"""The rules and pictures of `lab/Collect-v0`, one game at a time."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lab
from lab.env.game import (
    AGENT_COLOUR,
    COLOURS,
    FREE_CELLS,
    GROUND,
    INTERIOR_WALLS,
    MARGIN,
    N_FREE,
    OBJECTS,
    TILE,
    WALL,
    WALL_COLOUR,
)

EAST, SOUTH, WEST, NORTH, PICKUP = 1, 2, 3, 0, 4
# Agent at (1, 1); purple circle (1, 2), purple square (2, 1), beige circle (8, 8),
# beige square (2, 5), blue circle (7, 7), blue square (8, 1).
LAYOUT = [11, 12, 21, 88, 25, 77, 81]


def make(task: str = "purple_circle", **kwargs) -> gym.Env:
    return gym.make(lab.ENV_ID, task=task, **kwargs)


def fixed(task: str = "purple_circle", layout=LAYOUT, **kwargs) -> gym.Env:
    env = make(task, **kwargs)
    env.reset(seed=0, options={"layout": layout})
    return env


def cell_pixels(frame: np.ndarray, cell: int) -> np.ndarray:
    row, col = divmod(cell, 10)
    y, x = MARGIN + TILE * row, MARGIN + TILE * col
    return frame[y : y + TILE, x : x + TILE]


@pytest.mark.parametrize("env_id", [name for name in gym.registry if name.startswith("lab/")])
def test_every_registered_env_passes_the_gymnasium_checker(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=3)
    assert np.array_equal(env.render(), obs)
    for action in (1, 2, 2, 3, 0):  # render() shows the frame each step returned
        obs, *_ = env.step(action)
        assert np.array_equal(env.render(), obs)


def test_step_takes_every_action_the_action_space_contains_and_0_d_tensors():
    torch = pytest.importorskip("torch")
    space = gym.spaces.Discrete(5)
    accepted = [2, True, np.int64(2), np.int8(2), np.uint16(2), np.array(2), np.array(2, np.int32)]
    assert all(space.contains(action) for action in accepted)
    for action in [*accepted, torch.tensor(2), torch.tensor(2, dtype=torch.int8)]:
        env = fixed()
        expected = fixed().step(int(action))
        got = env.step(action)
        assert np.array_equal(got[0], expected[0]) and got[1:] == expected[1:], action
    refused = [5, -1, 2.0, np.float32(2), np.array([2]), np.array(2.0), "2", None]
    for action in [*refused, torch.tensor(2.0), torch.tensor([2])]:
        assert not space.contains(action) or action == 5
        with pytest.raises(ValueError, match="action must be an integer in 0..4"):
            fixed().step(action)


def test_a_stable_baselines3_model_plays_through_predict_and_step():
    """The loop SB3 users write: check_env, then model.predict -> env.step until done."""
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make(max_steps=30)
    sb3_check_env(env)
    model = sb3.DQN("CnnPolicy", env, buffer_size=64, learning_starts=0, seed=0, device="cpu")
    obs, _ = env.reset(seed=1)
    done, steps = False, 0
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        assert isinstance(action, np.ndarray) and action.shape == ()
        obs, _, terminated, truncated, info = env.step(action)
        done, steps = terminated or truncated, steps + 1
    assert steps == info["steps"] <= 30
    model.learn(total_timesteps=40)  # SB3's own loop steps the env too


def test_the_board_has_58_free_cells_inside_its_walls():
    assert WALL[0].all() and WALL[-1].all() and WALL[:, 0].all() and WALL[:, -1].all()
    assert all(WALL[row, col] for row, col in INTERIOR_WALLS)
    assert WALL.sum() == 36 + 6 and N_FREE == 58 == len(FREE_CELLS)


def test_moves_into_walls_leave_the_agent_in_place():
    env = fixed()
    for action in (NORTH, WEST):
        _, reward, terminated, truncated, _ = env.step(action)
        assert env.unwrapped.state[0] == 11 and reward == -0.1
        assert not terminated and not truncated
    env.reset(options={"layout": [25, 12, 21, 88, 26, 77, 81]})  # the agent at (2, 5)
    env.step(SOUTH)  # (3, 5) is an interior wall
    assert env.unwrapped.state[0] == 25


def test_moving_onto_an_object_neither_collects_nor_ends():
    env = fixed()
    _, reward, terminated, _, info = env.step(EAST)
    assert env.unwrapped.state[0] == 12 and reward == -0.1
    assert not terminated and info["collected"] is None


def test_pickup_on_an_empty_cell_is_a_plain_step():
    env = fixed()
    _, reward, terminated, truncated, info = env.step(PICKUP)
    assert reward == -0.1 and not terminated and not truncated
    assert info == {"steps": 1, "collected": None}


@pytest.mark.parametrize(
    ("task", "move", "expected", "collected"),
    [
        ("purple_circle", EAST, 1.0, "purple_circle"),
        ("purple_circle", SOUTH, -1.0, "purple_square"),
        ("beige_square", EAST, -1.0, "purple_circle"),
        ("purple_circle|purple_square", SOUTH, 1.0, "purple_square"),
    ],
)
def test_pickup_of_any_object_ends_the_episode_with_its_reward(task, move, expected, collected):
    env = fixed(task)
    env.step(move)
    _, reward, terminated, truncated, info = env.step(PICKUP)
    assert reward == expected and terminated and not truncated
    assert info == {"steps": 2, "collected": collected}


def test_truncation_at_max_steps():
    env = fixed(max_steps=3)
    assert [env.step(NORTH)[3] for _ in range(3)] == [False, False, True]
    env = fixed(max_steps=2)
    env.step(EAST)
    _, _, terminated, truncated, _ = env.step(PICKUP)
    assert terminated and not truncated


def test_the_default_step_limit_is_1000():
    env = fixed()
    truncations = [env.step(NORTH)[3] for _ in range(1000)]
    assert truncations.index(True) == 999


def test_layouts_are_seven_distinct_uniform_free_cells():
    env = make()
    n = 5800
    counts = np.zeros((7, 100))
    env.reset(seed=123)
    for _ in range(n):
        env.reset()
        state = env.unwrapped.state
        assert len(set(state.tolist())) == 7 and not WALL.ravel()[state].any()
        counts[np.arange(7), state] += 1
    # Each of the 7 things lands on each free cell with probability 1/58: a chi-square test with
    # 57 degrees of freedom per thing; 99.9% of uniform draws score below 97.
    expected = n / N_FREE
    chi2 = ((counts[:, FREE_CELLS] - expected) ** 2 / expected).sum(axis=1)
    assert (chi2 < 97).all(), chi2


def test_the_same_seed_gives_the_same_episode():
    def episode(seed):
        env = make()
        obs, _ = env.reset(seed=seed)
        frames, rng = [obs], np.random.default_rng(0)
        for action in rng.integers(0, 5, 50):
            frames.append(env.step(int(action))[0])
        return np.stack(frames)

    assert np.array_equal(episode(7), episode(7))
    assert not np.array_equal(episode(7), episode(8))


def test_layouts_as_row_col_pairs_and_bad_layouts():
    env = make()
    env.reset(options={"layout": [divmod(cell, 10) for cell in LAYOUT]})
    assert env.unwrapped.state.tolist() == LAYOUT
    for bad, message in [
        ([0, 12, 21, 88, 25, 77, 81], "wall"),
        ([11, 12, 12, 88, 25, 77, 81], "two objects"),
        ([11, 12, 21], "7 cells"),
        ([(1, 1), (1, 2), (2, 1), (8, 8), (2, 12), (7, 7), (8, 1)], r"row and col in 0..9"),
        ([(1, 1), (1, 2), (2, 1), (8, 8), (-1, 5), (7, 7), (8, 1)], r"row and col in 0..9"),
    ]:
        with pytest.raises(ValueError, match=message):
            env.reset(options={"layout": bad})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"agent": 11})


def test_unknown_tasks_and_bad_settings_are_refused_with_the_valid_choices():
    with pytest.raises(ValueError, match="'red_circle'.*purple_circle, purple_square"):
        make("red_circle")
    with pytest.raises(ValueError, match="max_steps must be a whole number >= 1, got 0"):
        make(max_steps=0)
    with pytest.raises(ValueError, match=r"action must be an integer in 0..4 \(.*\), got 5"):
        fixed().step(5)


def test_frames_show_each_object_in_its_colour_and_shape():
    frame, _ = make().reset(options={"layout": LAYOUT})
    assert frame.shape == (84, 84, 3) and frame.dtype == np.uint8
    assert (frame[:MARGIN] == WALL_COLOUR).all()
    for name, cell in zip(OBJECTS, LAYOUT[1:], strict=True):
        colour, shape = name.split("_")
        pixels = cell_pixels(frame, cell)
        assert (pixels[4, 4] == COLOURS[colour]).all()
        assert (pixels[0, 0] == GROUND).all()
        corner = pixels[1, 1]  # a square fills its corner, a circle leaves it bare
        assert (corner == (COLOURS[colour] if shape == "square" else GROUND)).all()
    assert (cell_pixels(frame, 33)[4, 4] == GROUND).all()  # an empty cell
    assert (cell_pixels(frame, 44)[4, 4] == WALL_COLOUR).all()  # an interior wall


def test_an_agent_on_an_object_looks_unlike_either_alone():
    env = fixed()
    alone = cell_pixels(env.step(NORTH)[0], 11).copy()
    on_circle = cell_pixels(env.step(EAST)[0], 12).copy()
    circle = cell_pixels(env.step(WEST)[0], 12).copy()
    assert (alone[4, 4] == AGENT_COLOUR).all() and (on_circle[4, 4] == AGENT_COLOUR).all()
    assert not np.array_equal(on_circle, alone) and not np.array_equal(on_circle, circle)
    assert (on_circle[2, 2] == COLOURS["purple"]).all() and (alone[2, 2] == GROUND).all()


def test_a_frame_depends_on_the_layout_alone():
    env = fixed()
    for action in (EAST, SOUTH, WEST, NORTH, EAST):
        walked, *_ = env.step(action)
    drawn, _ = make().reset(options={"layout": env.unwrapped.state})
    assert np.array_equal(walked, drawn)
