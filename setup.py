"""Build hook: ship the top-level ``models/``, ``assets/`` and ``firmware/`` inside the wheel.

The repository keeps the data beside the package; an installed wheel finds it as the package
data ``hule_viz/_data/models`` and ``hule_viz/_data/assets`` (see ``hule_viz/resources.py``)
and the firmware's C sources as ``hule_viz/_data/firmware`` (``hule_viz/device/build.py``
compiles the simulated device from them).
Everything else about the package is declared in ``pyproject.toml``.
"""

from setuptools import find_packages, setup

DATA = {
    "hule_viz._data.models": "models",
    "hule_viz._data.assets": "assets",
    "hule_viz._data.firmware": "firmware",
}

setup(
    packages=[*find_packages(include=["hule_viz", "hule_viz.*"]), *DATA],
    package_dir=DATA,
    package_data={
        "hule_viz": ["py.typed"],
        "hule_viz._data.models": ["*.xml"],
        "hule_viz._data.assets": ["**/*.json", "**/*.csv", "**/*.png", "*.json"],
        "hule_viz._data.firmware": ["**/*.c", "**/*.h", "**/*.ino"],
    },
    exclude_package_data={"": ["*.partial"]},
)
