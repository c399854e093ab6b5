"""The shipped scene files: installed as the package ``sim._scenes`` (see ``pyproject.toml``);
find them with :func:`sim.resources.resource_path` (``resource_path("scenes", "demo.yaml")``)."""
