"""binpick/BinPick-v0: registered by `import binpick`, passes Gymnasium's checker, one physical pick per step."""

import warnings

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

import binpick  # noqa: F401  (registers the environment)
from binpick.cell.sensing import perception_request
from binpick.perception import make_proposer


def test_the_environment_passes_the_gymnasium_checker():
    env = gymnasium.make("binpick/BinPick-v0", objects=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's advice to normalise the action box
        check_env(env.unwrapped)
    env.close()


def test_a_good_grasp_delivers_an_object_and_reset_is_deterministic():
    env = gymnasium.make("binpick/BinPick-v0", objects=3)
    obs, info = env.reset(seed=2)  # seed 0 is hard since issue 37, seed 1 since rigid parts (issue 47); 2-6 deliver
    again, _ = env.reset(seed=2)
    assert np.array_equal(obs["depth"], again["depth"]) and np.array_equal(obs["rgb"], again["rgb"])
    assert info["remaining"] == 3
    u = env.unwrapped
    grasp = make_proposer("analytic")(perception_request(u.cell.wc, u._frame, 5))[0]
    obs, reward, terminated, truncated, info = env.step(u.action(grasp))
    assert (reward, info["outcome"]) == (1.0, "success")
    assert info["remaining"] == 2 and not terminated and not truncated
    assert info["cycle_s"] > 1.0 and info["mpph"] > 0
    # A grasp in mid-air above the tote reaches nothing: a failure, reward 0, the pile unchanged.
    miss = u.action(grasp)
    miss[2] = u.action_space.high[2]  # the action space's top, 5 cm above the rim
    _, reward, _, _, info = env.step(miss)
    assert reward == 0.0 and info["outcome"] == "failure" and info["remaining"] == 2
    env.close()
