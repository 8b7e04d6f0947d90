"""System identification toolbox shared by baselines and research code."""
