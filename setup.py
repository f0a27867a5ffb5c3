"""Which import packages the distribution holds and the folders they come from.

Everything else about the build is in ``pyproject.toml``. Three folders, three import names:

- ``ident/``: the library, ``ident`` and its subpackages;
- ``service/ident_service/``: the HTTP service, ``ident_service`` (never a bare ``service``,
  which would collide with other installed packages of that name);
- ``datasets/``: the bundled robots and sample logs, installed as the data package
  ``ident.datasets`` and found with ``importlib.resources`` (``ident.robot.datasets_dir``).

``ident_service.web`` (the service's web page: HTML, CSS, JavaScript) is a data package too.
"""

from setuptools import find_packages, setup

setup(
    packages=[
        *find_packages(".", include=["ident", "ident.*"]),
        *find_packages("service", include=["ident_service", "ident_service.*"]),
        *("ident.datasets", "ident.datasets.logs", "ident.datasets.robots"),
        "ident.datasets.robots.LICENSES",
        "ident_service.web",  # the page at / (index.html, ES modules, CSS): data only
    ],
    package_dir={"ident_service": "service/ident_service", "ident.datasets": "datasets"},
)
