"""``import vibrogym`` imports no Gymnasium and still registers the envs in either import
order (the one-shot import hook of :mod:`vibrogym`); the plants stay numpy/scipy only.

Each case runs in a fresh interpreter (``sys.modules`` of this one already holds Gymnasium).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vibrogym.envs import catalog

ROOT = Path(__file__).resolve().parents[1]
IDS = catalog.env_ids()  # (the catalog imports no Gymnasium)
#: Physics and toolbox modules, every catalog plant's included: none may import Gymnasium.
PHYSICS = [
    "vibrogym",
    "vibrogym.plants.linear",
    "vibrogym.plants",
    *(e.plant for e in catalog.ENVS),
    "vibrogym.identification.pbsid",
    "vibrogym.errors",
]


def _run(code: str) -> str:
    r = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


@pytest.mark.parametrize("module", PHYSICS)
def test_no_gymnasium_behind_physics_imports(module):
    out = _run(
        f"import json, sys, {module}\n"
        "print(json.dumps(sorted(m for m in sys.modules "
        "if m.split('.')[0] == 'gymnasium')))"
    )
    assert json.loads(out) == []


# the same checks after either import order: make, make_vec (the native vector entry point),
# the spec's JSON (string entry points), the hook gone from sys.meta_path afterwards
CHECK = """
import sys
import gymnasium as gym
for env_id in {ids!r}:
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    assert type(vec).__name__.endswith("VectorEnv") and vec.num_envs == 2
    assert gym.spec(env_id).to_json().startswith('{{"id": "' + env_id)
    env.close(); vec.close()
assert not [f for f in sys.meta_path if type(f).__name__ == "_RegisterAfterGymnasium"]
print("ok")
"""


@pytest.mark.parametrize(
    "first",
    [
        "import vibrogym",
        "import gymnasium",
        "import gymnasium.spaces",
        "import vibrogym.envs.catalog",
        "import vibrogym.plants.linear",
    ],
)
def test_registration_in_either_import_order(first):
    imports = {
        "import vibrogym": "import vibrogym; import gymnasium",
        "import gymnasium": "import gymnasium; import vibrogym",
        "import gymnasium.spaces": "import vibrogym; import gymnasium.spaces",
        "import vibrogym.envs.catalog": "import vibrogym.envs.catalog",
        "import vibrogym.plants.linear": "import vibrogym.plants.linear; import gymnasium",
    }
    assert _run(imports[first] + "\n" + CHECK.format(ids=IDS)) == "ok"


def test_gymnasium_module_syntax_and_the_untouched_loader():
    """``gym.make("vibrogym:<id>")`` (Gymnasium's own ``module:EnvId`` form) works, and
    Gymnasium's module keeps its own loader (the hook's wrapper leaves no trace)."""
    code = (
        "import vibrogym, gymnasium as gym, importlib.machinery as m\n"
        "assert type(gym.__loader__) is m.SourceFileLoader, gym.__loader__\n"
        "assert type(gym.__spec__.loader) is m.SourceFileLoader\n"
        "print('ok')"
    )
    assert _run(code) == "ok"
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('vibrogym:vibrogym/InvertedL-v1'); print(env.spec.id)"
    )
    assert _run(code) == "vibrogym/InvertedL-v1"


def test_help_imports_neither_scipy_nor_torch():
    """``vibrogym --help`` builds every subcommand's parser without the designs' scipy or
    the agents' torch (lazy imports: it took 2-14 s with them; measured in the README)."""
    out = _run(
        "import json, sys\n"
        "from vibrogym.cli import build_parser\n"
        "build_parser().format_help()\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & "
        "{'scipy', 'torch', 'stable_baselines3', 'matplotlib', 'numba'})))"
    )
    assert json.loads(out) == []


def test_a_missing_rl_extra_is_one_line_naming_it():
    """Without torch, playing a saved agent is a one-line error naming the rl extra (exit 2)
    (a meta-path finder hides torch and stable-baselines3 in a fresh interpreter)."""
    code = (
        "import sys\n"
        "class Hide:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('torch', 'stable_baselines3', 'sb3_contrib'):\n"
        "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
        "sys.meta_path.insert(0, Hide())\n"
        "from vibrogym.cli import main\n"
        "sys.exit(main(['evaluate', '--env', 'vibrogym/ViscoelasticBeam-v1', "
        "'--controller', 'reference_agents/ppo_1e5-beam_impulse-s1']))\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=300,
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        "vibrogym evaluate: error: this needs torch, part of the rl extra: pip install "
        "'vibrogym[rl]'"
    ]
