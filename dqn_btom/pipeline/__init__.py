"""Running one config: the typed schema and builder, the tasks, ``dqn-btom-train`` / ``-eval``, run folders,
progress lines and the machine record. The two studies built on it live in ``paper/`` and ``population/``."""
