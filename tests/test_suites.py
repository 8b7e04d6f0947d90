"""Suite configs: validation messages, YAML number handling, expansion and job keys.

The baselines a suite's ``"*"`` stands for come from the baseline registry
(:func:`vibrogym.baselines.available`, what ``vibrogym bench`` expands with), so the
expectations below grow with the registry and the catalog."""

import hashlib
import json

import pytest

from vibrogym.baselines import available
from vibrogym.evaluation import suites as S
from vibrogym.safe_yaml import YAMLInputError, load_yaml

INV, AMB = "vibrogym/InvertedL-v1", "vibrogym/AMBSpindle-v1"


def parse(text, name="t", **kw):
    return S.suite_from_dict(load_yaml(text), name, **kw)


BASE = """
jobs:
  - env: vibrogym/InvertedL-v1
    scenarios: {impulse: {options: {excitation: {kind: impulse}}}}
    controllers: [open_loop, lqg]
    seeds: [0, 1]
    episode_length_s: 2.56
"""


def test_bundled_suites_load_and_expand():
    assert {"quick", "standard"} <= set(S.available_suites())
    for name in ("quick", "standard"):
        suite = S.load_suite(name)
        jobs = S.expand(suite, available=available)
        assert len({j.key for j in jobs}) == len(jobs)
        assert {j.env_id for j in jobs} == set(S.KNOWN_ENV_IDS)  # every env
        for env_id in S.KNOWN_ENV_IDS:  # every baseline on every env
            assert {j.controller for j in jobs if j.env_id == env_id} >= set(available(env_id))


def test_quick_suite_is_small_and_standard_has_the_payload_experiment():
    quick = S.expand(S.load_suite("quick"), available=available)
    baseline_jobs = [j for j in quick if j.controller_spec.kind == "baseline"]
    # one job per (env, baseline) pair
    assert len(baseline_jobs) == sum(len(available(e)) for e in S.KNOWN_ENV_IDS)
    agents = {j.controller_spec.agent for j in quick if j.controller_spec.kind == "agent"}
    assert agents and all((S.SUITES_DIR.parents[1] / a / "agent.json").is_file() for a in agents)
    assert all(j.episode_length_s <= 3.0 for j in quick)
    std = S.expand(S.load_suite("standard"), available=available)
    pay = [j for j in std if j.scenario == "payload_change_10g"]
    assert pay and {j.seed for j in pay} == {0, 1, 2, 3, 4}
    opts = pay[0].scenario_options
    assert pay[0].env_kwargs["tip_mass"] == 0.002  # designed for 2 g
    assert opts["payload_changes"] == [{"time": 2.56, "tip_mass": 0.010}]
    twenty = next(j for j in std if j.scenario == "payload_change_20g")
    assert twenty.scenario_options["payload_changes"][0]["tip_mass"] == 0.020
    beam = {j.controller for j in std if j.env_id == "vibrogym/ViscoelasticBeam-v1"}
    assert {"lqg", "lqg_method2", "lqg_subspace"} <= beam  # model-accuracy study (lqg = Method 1)


def test_expand_is_the_cartesian_product_in_a_fixed_order():
    jobs = S.expand(parse(BASE))
    assert [(j.controller, j.seed) for j in jobs] == [
        ("open_loop", 0),
        ("open_loop", 1),
        ("lqg", 0),
        ("lqg", 1),
    ]
    assert all(j.episode_length_s == 2.56 and j.suite == "t" for j in jobs)


def test_job_key_is_sha256_of_the_documented_canonical_config():
    job = S.expand(parse(BASE))[0]
    config = {
        "schema": 2,
        "suite": "t",
        "env_id": "vibrogym/InvertedL-v1",
        "env_kwargs": {},
        "scenario": {"name": "impulse", "options": {"excitation": {"kind": "impulse"}}},
        "controller": {"label": "open_loop", "baseline": "open_loop", "agent": None, "options": {}},
        "seed": 0,
        "episode_length_s": 2.56,
    }
    text = json.dumps(config, sort_keys=True, separators=(",", ":"))
    assert job.config() == config
    assert job.key == hashlib.sha256(text.encode()).hexdigest()[:32]
    # Stable across loads and YAML spellings; any change to the config changes it.
    same = parse(BASE.replace("seeds: [0, 1]", "seeds: [0]").replace("2.56", "256e-2"))
    assert S.expand(same)[0].key == job.key
    other = parse(BASE.replace("kind: impulse", "kind: impulse, time: 0.1"))
    assert S.expand(other)[0].key != job.key
    assert S.expand(parse(BASE, name="u"))[0].key != job.key  # the suite is part of it


def test_yaml_reads_exponent_numbers_as_floats():
    data = load_yaml("a: 1e6\nb: -2.5E-3\nc: 1.0e+3\nd: '1e6'\ne: 12\nf: 1_000")
    assert data == {"a": 1e6, "b": -2.5e-3, "c": 1e3, "d": "1e6", "e": 12, "f": 1000}
    assert isinstance(data["a"], float)
    # A quoted or foreign-parsed '1e6' in a number field is accepted as the number.
    suite = S.suite_from_dict(
        {
            "jobs": [
                {
                    "env": "vibrogym/InvertedL-v1",
                    "scenarios": {"s": {"episode_length_s": "2e0"}},
                    "controllers": ["lqg"],
                    "seeds": [0],
                    "episode_length_s": "1e1",
                }
            ]
        },
        "t",
    )
    assert suite.entries[0].episode_length_s == 10.0
    assert suite.entries[0].scenarios[0].episode_length_s == 2.0


@pytest.mark.parametrize(
    "change, message",
    [
        (
            ("seeds: [0, 1]", "seeds: abc"),
            "suites.t.jobs[0].seeds: 'abc' is not a list of integers",
        ),
        (("seeds: [0, 1]", "seeds: [0, 0]"), "jobs[0].seeds: [0, 0] is not a list of distinct"),
        (("seeds: [0, 1]", "seeds: [-1]"), "jobs[0].seeds: [-1] is not a list of integers in"),
        (("seeds: [0, 1]", "seeds: [true]"), "jobs[0].seeds: [True] is not a list of integers"),
        (
            ("episode_length_s: 2.56", "episode_length_s: -1"),
            "jobs[0].episode_length_s: -1 is not in the allowed range [1e-06, 100000] s",
        ),
        (
            ("episode_length_s: 2.56", "episode_length_s: long"),
            "jobs[0].episode_length_s: 'long' is not a number",
        ),
        (
            ("env: vibrogym/InvertedL-v1", "env: vibrogym/InvertedL-v2"),
            "jobs[0].env: 'vibrogym/InvertedL-v2' is not one of",
        ),
        (
            ("env: vibrogym/InvertedL-v1", "env: InvertedL"),
            "jobs[0].env: 'InvertedL' is not an env id",
        ),
        (("seeds: [0, 1]", "seed: [0, 1]"), "jobs[0]: unknown key 'seed' (did you mean 'seeds'?)"),
        (
            ("controllers: [open_loop, lqg]", "controllers: []"),
            "jobs[0].controllers: [] is not a non-empty list",
        ),
        (
            ("controllers: [open_loop, lqg]", "controllers: [lqg, lqg]"),
            "labels ['lqg'] appear more",
        ),
        (
            ("controllers: [open_loop, lqg]", "controllers: [{baseline: lqg, agent: a/b}]"),
            "jobs[0].controllers[0]: {'baseline': 'lqg', 'agent': 'a/b'} must have exactly one",
        ),
        (
            ("controllers: [open_loop, lqg]", "controllers: [{baseline: lqg, options: 3}]"),
            "jobs[0].controllers[0].options: 3 is not a mapping",
        ),
        (("{impulse: {options:", "{impulse: {option:"), "scenarios.impulse: unknown key 'option'"),
        (
            ("{impulse: {options: {excitation: {kind: impulse}}}}", "[impulse]"),
            "jobs[0].scenarios: ['impulse'] is not a mapping of scenario name",
        ),
    ],
)
def test_validation_errors_name_the_field_the_value_and_what_is_allowed(change, message):
    text = BASE.replace(*change)
    assert text != BASE
    with pytest.raises(S.SuiteError) as exc:
        parse(text)
    assert message in str(exc.value)


def test_structural_errors():
    with pytest.raises(S.SuiteError, match=r"suites.t: missing required key 'jobs'"):
        parse("description: x")
    with pytest.raises(S.SuiteError, match=r"suites.t.jobs\[0\]: missing required key 'seeds'"):
        parse(BASE.replace("    seeds: [0, 1]\n", ""))
    with pytest.raises(YAMLInputError, match="duplicate key 'seeds' at line"):
        load_yaml("seeds: [0]\nseeds: [1]\n")
    with pytest.raises(S.SuiteError, match="not one of .*did you mean 'lqg'"):
        parse(BASE.replace("lqg]", "lqgg]"), controllers=["open_loop", "lqg"])
    with pytest.raises(S.SuiteError, match=r"suite 'quik' is not one of .*did you mean 'quick'"):
        S.load_suite("quik")
    with pytest.raises(S.SuiteError, match=r"'\*' needs the baseline registry"):
        S.expand(S.load_suite("quick"))
    dup = BASE + BASE.split("jobs:\n")[1]
    with pytest.raises(S.SuiteError, match=r"jobs\[1\]: job .* repeats jobs\[0\]"):
        S.expand(parse(dup))


def test_defaults_controllers_agents_and_star():
    text = """
name: mine
defaults: {seeds: [3], episode_length_s: 1e0, controllers: ["*", {baseline: lqg, label: lqg_r,
           options: {control_weight_scale: 1e-1}}, ./agents/ppo-invl/]}
jobs:
  - env: vibrogym/InvertedL-v1
    scenarios: {a: {}}
  - env: vibrogym/AMBSpindle-v1
    scenarios: {b: {episode_length_s: 0.25}}
    seeds: [7, 8]
"""
    suite = parse(text, name="file_stem")
    assert suite.name == "mine"  # the file's own name wins over the file stem
    jobs = S.expand(suite, available=available)
    inv = [j for j in jobs if j.env_id == INV]
    star = sorted(available(INV))  # "*": the env's baselines, sorted, then the explicit ones
    assert {"lqg", "open_loop", "pole_placement"} <= set(star)
    assert [j.controller for j in inv] == star + ["lqg_r", "ppo-invl"]
    assert inv[len(star)].controller_spec.options == {"control_weight_scale": 0.1}
    agent = inv[len(star) + 1].controller_spec
    assert agent.kind == "agent" and agent.agent == "./agents/ppo-invl/"
    assert all(j.seed == 3 and j.episode_length_s == 1.0 for j in inv)
    amb = [j for j in jobs if j.env_id == AMB]
    assert {j.seed for j in amb} == {7, 8} and {j.episode_length_s for j in amb} == {0.25}
    assert len(amb) == 2 * (len(available(AMB)) + 2)  # its baselines, lqg_r, the agent
