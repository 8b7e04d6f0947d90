"""A bundled task cut down for end-to-end tests (imported by test modules; not a test)."""

from pathlib import Path

import yaml

from vibrogym.tasks.spec import TASKS_DIR


def small_impulse_task(folder: Path, controllers: list[str]) -> tuple[Path, dict]:
    """``inverted_l_impulse`` with 1 s episodes, one test scenario x 2 seeds, one validation
    sample x 1 seed and lqg tuned on a 2-point grid, written to ``folder``; (path, data)."""
    data = yaml.safe_load((TASKS_DIR / "inverted_l_impulse.yaml").read_text())
    data["episode_length_s"] = 1.0
    data["test"]["seeds"] = [1000, 1001]
    data["test"]["scenarios"] = {"short_vertical": data["test"]["scenarios"]["short_vertical"]}
    for ev in data["training"]["events"].values():
        ev["time"] = [0.05, 0.9]
    data["controllers"] = list(controllers)
    data["tuning"] = {"lqg": {"control_weight_scale": [0.03125, 1.0]}}
    data["validation"].update(samples=1, seeds=[100])
    path = folder / "inverted_l_impulse.yaml"
    path.write_text(yaml.safe_dump(data))
    return path, data
