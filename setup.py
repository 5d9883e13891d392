"""The part of the build that pyproject.toml cannot say: the repository's top-level ``assets/``
ships inside the package as ``oceanlab/assets`` (the bundles ``bundle-*`` and the stored results
only)."""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["oceanlab", "oceanlab.*"]), "oceanlab.assets"],
    package_dir={"oceanlab.assets": "assets"},
    package_data={"oceanlab.assets": ["bundle-*/*", "results/*.json", "results/hadisst/*.json"]},
    include_package_data=False,
)
