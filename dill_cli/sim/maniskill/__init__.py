"""ManiSkill3 (SAPIEN) behind the common adapter (:mod:`.adapter`) and its motion-planner source tasks
(:mod:`.tasks`). Importing this package imports nothing; importing :mod:`.adapter` loads SAPIEN."""
