"""Official boards are reproducible from the package alone (issue 30, item 2).

An installed plugin package (a real ``*.dist-info`` with ``vibrogym.controllers`` entry
points on ``sys.path``, as pip leaves it) changes no bundled board's job list; it joins one
only when named (``select`` = ``--controller NAME``, ``load_plugin`` = ``--plugin
MODULE``), its jobs then carry its distribution and version, and the page says so. A
plugin may not take a built-in baseline's name.
"""

import textwrap

import pytest

from vibrogym.baselines import registry
from vibrogym.evaluation import leaderboard, task_board
from vibrogym.evaluation.store import ResultStore
from vibrogym.evaluation.suites import ControllerSpec, Job
from vibrogym.tasks import load_task
from vibrogym.tasks.jobs import task_jobs
from vibrogym.tasks.tuning import Selection

PLUGIN = '''
"""A separate package's controllers (test fixture)."""
import numpy as np

from vibrogym.baselines import BaseController, register


class Zero(BaseController):
    name = "zero"

    def __init__(self, env):
        super().__init__(env.action_space.shape)

    def act(self, observation):
        return np.zeros(self.action_shape, dtype=np.float32)


@register("vf_registered", "registers on import")
def make_registered(env):
    return Zero(env)


def make_builder(env):
    """A builder function advertised directly."""
    return Zero(env)
'''


@pytest.fixture()
def fresh_registry(monkeypatch):
    """The registry as a new process has it: built-ins loaded, no plugin named, entry
    points and ``VIBROGYM_PLUGINS`` not yet read (restored afterwards)."""
    registry.describe()
    monkeypatch.setattr(
        registry,
        "_REGISTRY",
        {n: s for n, s in registry._REGISTRY.items() if s.origin == "builtin"},
    )
    monkeypatch.setattr(registry, "_LOADED", False)
    monkeypatch.setattr(registry, "_SELECTED_MODULES", set())
    monkeypatch.setattr(registry, "_SELECTED_NAMES", set())
    monkeypatch.setenv(registry.PLUGINS_ENV, "")  # restored afterwards even if absent now
    monkeypatch.delenv(registry.PLUGINS_ENV)  # (load_plugin below sets it)
    return registry


def install(tmp_path, monkeypatch, entry_points: str, module: str = "vf_fence_demo"):
    """``pip install`` of a package: its module and a ``*.dist-info`` on ``sys.path``."""
    monkeypatch.delitem(__import__("sys").modules, module, raising=False)
    (tmp_path / f"{module}.py").write_text(PLUGIN)
    dist = tmp_path / "vf_fence_demo-0.3.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: vf-fence-demo\nVersion: 0.3\n")
    (dist / "entry_points.txt").write_text(
        "[vibrogym.controllers]\n" + textwrap.dedent(entry_points)
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_LOADED", False)  # a new process reads the entry points


ENTRY_POINTS = """\
vf_module = vf_fence_demo
vf_builder = vf_fence_demo:make_builder
"""


def _task_keys(task):
    selections = {b: Selection(b, {}, 0.0, (), 1) for b in task.tuning}
    return {j.key for j in task_jobs(task, bundled=False, selections=selections)}


def test_installing_a_plugin_changes_no_bundled_board(fresh_registry, tmp_path, monkeypatch):
    from vibrogym.commands.bench import suite_jobs

    task = load_task("inverted_l_payload")
    before_task = _task_keys(task)
    before_suite = {j.key for j in suite_jobs("quick", [])[1]}
    install(tmp_path, monkeypatch, ENTRY_POINTS)
    assert {"vf_builder", "vf_registered"} <= set(registry.available(installed=True))
    assert not {"vf_builder", "vf_registered"} & set(registry.available())
    assert _task_keys(task) == before_task
    assert {j.key for j in suite_jobs("quick", [])[1]} == before_suite
    assert registry.provenance("vf_builder") == {"name": "vf-fence-demo", "version": "0.3"}


def test_a_named_plugin_joins_with_its_version(fresh_registry, tmp_path, monkeypatch):
    task = load_task("inverted_l_payload")
    before = _task_keys(task)
    install(tmp_path, monkeypatch, ENTRY_POINTS)
    registry.select("vf_builder")  # bench --controller vf_builder
    jobs = task_jobs(
        task, bundled=False, selections={b: Selection(b, {}, 0.0, (), 1) for b in task.tuning}
    )
    added = [j for j in jobs if j.key not in before]
    assert added and {j.controller for j in added} == {"vf_builder"}
    assert added[0].config()["controller"]["plugin"] == {"name": "vf-fence-demo", "version": "0.3"}
    assert "vf_registered" not in {j.controller for j in jobs}
    registry.load_plugin("vf_fence_demo")  # --plugin vf_fence_demo: all its controllers
    assert {"vf_builder", "vf_registered"} <= set(registry.available(task.env_id))
    with pytest.raises(registry.ParameterError, match="'vf_biulder' is not one of"):
        registry.select("vf_biulder")


def test_a_plugin_may_not_take_a_builtin_name(fresh_registry, tmp_path, monkeypatch):
    def make_lqg(env):
        return None

    with pytest.raises(registry.PluginError, match="'lqg', the name of a built-in baseline"):
        registry.register("lqg", "a shadow")(make_lqg)
    install(tmp_path, monkeypatch, "lqg = vf_fence_demo:make_builder\n")
    with pytest.raises(registry.PluginError, match="plugin 'vf-fence-demo' registers 'lqg'"):
        registry.available()
    assert registry._REGISTRY["lqg"].origin == "builtin"


def _row_store(task, plugin=None):
    store = ResultStore(":memory:")
    for label in ("open_loop", "vf"):
        spec = ControllerSpec(label=label, baseline=label, plugin=plugin if label == "vf" else None)
        for sc in task.test.scenarios[:1]:
            job = Job(
                suite=task.suite_name,
                env_id=task.env_id,
                scenario=sc.name,
                controller=label,
                seed=task.test.seeds[0],
                controller_spec=spec,
            )
            store.record(job, {"lq_cost": 1.0 if label == "open_loop" else 0.5})
    return store


def test_the_pages_say_which_plugins_produced_them():
    import vibrogym

    task = load_task("inverted_l_payload")
    plugin = {"name": "vf-fence-demo", "version": "0.3"}
    with_plugin = task_board.to_markdown(
        [task_board.build_board(_row_store(task, plugin), task, n_resamples=50)]
    )
    assert (
        f"Produced by vibrogym {vibrogym.__version__} plus plugins: vf-fence-demo 0.3 (vf)."
        in with_plugin
    )
    assert "plugins: vf-fence-demo 0.3 (vf)" in task_board.to_html(
        [task_board.build_board(_row_store(task, plugin), task, n_resamples=50)]
    )
    plain = task_board.to_markdown([task_board.build_board(_row_store(task), task, n_resamples=50)])
    assert "(built-in controllers only)" in plain
    hostile = {"name": "x|<b>", "version": "1"}  # the store's text, escaped in Markdown
    page = task_board.to_markdown(
        [task_board.build_board(_row_store(task, hostile), task, n_resamples=50)]
    )
    assert "plugins: x\\|&lt;b> 1 (vf)" in page and "<b>" not in page
    board = leaderboard.build_tables(_row_store(task, plugin))
    assert leaderboard.to_markdown(board).startswith(
        f"Produced by vibrogym {vibrogym.__version__} plus plugins: vf-fence-demo 0.3 (vf)."
    )
    assert "plugins: vf-fence-demo 0.3 (vf)" in leaderboard.to_html(board)


def test_bench_controller_must_name_a_controller_of_the_board(fresh_registry, tmp_path, capsys):
    import json

    from vibrogym.cli import main

    def make_amb_only(env):
        return None

    registry.register("amb_only", "AMB only", env_ids=["vibrogym/AMBSpindle-v1"])(make_amb_only)
    suite = tmp_path / "tiny.yaml"
    suite.write_text(
        json.dumps(
            {
                "name": "tiny",
                "defaults": {"seeds": [0], "controllers": ["*"]},
                "jobs": [
                    {
                        "env": "vibrogym/InvertedL-v1",
                        "episode_length_s": 0.5,
                        "scenarios": {"impulse": {"options": {}}},
                    }
                ],
            }
        )
    )
    argv = [
        "bench",
        "--suite",
        str(suite),
        "--store",
        str(tmp_path / "r.sqlite"),
        "--no-progress",
        "--controller",
    ]
    assert main(argv + ["amb_only"]) == 2
    assert (
        "--controller 'amb_only' applies to none of the envs of suite 'tiny' (it applies "
        "to ['vibrogym/AMBSpindle-v1'])"
    ) in capsys.readouterr().err
    assert main(argv + ["amb_onyl"]) == 2
    assert "did you mean 'amb_only'" in capsys.readouterr().err
    assert not (tmp_path / "r.sqlite").exists()
