"""Bundled tasks cut down for end-to-end tests (imported by test modules; not a test)."""

from pathlib import Path

import yaml

from vibrogym.tasks.spec import TASKS_DIR


def _cut_down(
    name: str, folder: Path, controllers: list[str], scenarios: dict, tuning: dict
) -> tuple[Path, dict]:
    """Bundled task ``name`` with 1 s episodes (training events within it), the test
    ``scenarios`` x 2 seeds, one validation sample x 1 seed, the ``controllers`` and the
    ``tuning`` grids, written to ``folder``; (path, data)."""
    data = yaml.safe_load((TASKS_DIR / f"{name}.yaml").read_text())
    data["episode_length_s"] = 1.0
    data["test"]["seeds"] = [1000, 1001]
    data["test"]["scenarios"] = (
        scenarios(data["test"]["scenarios"]) if callable(scenarios) else scenarios
    )
    for ev in data["training"]["events"].values():
        ev["time"] = [0.05, 0.9]
    data["controllers"] = list(controllers)
    data["tuning"] = tuning
    data["validation"].update(samples=1, seeds=[100])
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path, data


def small_impulse_task(folder: Path, controllers: list[str]) -> tuple[Path, dict]:
    """``inverted_l_impulse`` with 1 s episodes, one test scenario x 2 seeds, one validation
    sample x 1 seed and lqg tuned on a 2-point grid, written to ``folder``; (path, data)."""
    return _cut_down(
        "inverted_l_impulse",
        folder,
        controllers,
        lambda bundled: {"short_vertical": bundled["short_vertical"]},
        {"lqg": {"control_weight_scale": [0.03125, 1.0]}},
    )


def small_payload_task(folder: Path, controllers: list[str]) -> tuple[Path, dict]:
    """``inverted_l_payload`` with 1 s episodes, one test scenario (2 g, 10 g from 0.5 s, a
    3 mN s impulse: beyond training) x 2 seeds, one validation sample x 1 seed and lqg
    tuned on one point, written to ``folder``; (path, data)."""
    jump = {
        "held_out": "extrapolation",
        "options": {
            "tip_mass": 0.002,
            "payload_changes": [{"time": 0.5, "tip_mass": 0.010}],
            "excitation": [{"kind": "impulse", "time": 0.05, "amplitude": 3.0e-3}],
        },
    }
    return _cut_down(
        "inverted_l_payload",
        folder,
        controllers,
        {"jump": jump},
        {"lqg": {"control_weight_scale": [0.03125]}},
    )
