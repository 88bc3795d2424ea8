"""Load a trained agent and its JSON sidecar."""

from __future__ import annotations

import json
from pathlib import Path

_CLASSES = {"sac": "SAC", "td3": "TD3", "ppo": "PPO", "sbx_sac": "SAC"}  # sbx_sac: SBX's (agents.sbx_sac)


def load_agent(path, device: str = "cpu"):
    """Return ``(model, sidecar)`` for ``path`` (the ``.zip``, the ``.json`` or the name without suffix).

    The sidecar's ``algo`` picks the SB3 class. The model is loaded without an env;
    ``model.predict(obs, deterministic=True)`` gives the residual action in [-1, 1].
    """
    p = Path(path)
    zip_path = p if p.suffix == ".zip" else p.with_suffix(".zip")
    json_path = zip_path.with_suffix(".json")
    if not zip_path.is_file():
        raise FileNotFoundError(f"no model at {zip_path}")
    if not json_path.is_file():
        raise FileNotFoundError(f"no sidecar at {json_path} (agents.train.train writes it next to the model)")
    sidecar = json.loads(json_path.read_text())
    algo = sidecar.get("algo")
    if algo not in _CLASSES:
        raise ValueError(f"sidecar {json_path} has algo={algo!r}; valid: {', '.join(_CLASSES)}")
    if algo == "sbx_sac":
        from agents.sbx_sac import require_sbx

        return require_sbx().SAC.load(zip_path), sidecar
    import stable_baselines3 as sb3

    model = getattr(sb3, _CLASSES[algo]).load(zip_path, device=device)
    return model, sidecar
