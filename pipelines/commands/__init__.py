"""Sub-commands of the ``magran`` CLI, one module each (discovered by :mod:`pipelines.cli`)."""
