"""The bundled data of ident: robot descriptions (``robots/``) and small sample logs (``logs/``).

Not code: the files are found with :mod:`importlib.resources` by
:func:`ident.robot.datasets_dir`, in a source checkout (the top-level ``datasets/`` folder) and
in an installed wheel alike. ``make_*.py`` beside them regenerate them.
"""
