"""Hydra config tree and the presets (weather, lead, driver, ...): one YAML per option."""
