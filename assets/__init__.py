"""The shipped models, body rigs and robot URDFs: installed as the package ``pointcog._assets``
(see ``pyproject.toml``); find them with :func:`pointcog.resources.asset_path`."""
