"""ament_python package ptos_servo (also pip-installable into the project's venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ptos_servo"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["ptos_servo", "ptos_servo.*", "ptos_sim", "ptos_sim.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    package_data={PACKAGE: ["py.typed"], "ptos_sim.canopen": ["*.eds"]},
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ptos_servo maintainers",
    maintainer_email="maintainers@ptos-servo.org",
    description="Robust PTOS servo positioning on ROS 2 Jazzy",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "ptos = ptos_servo.cli.main:program",
            "controller = ptos_servo.cli.controller:main",
            "simulator = ptos_servo.cli.simulator:main",
            "canopen_master = ptos_servo.cli.canopen:main",
        ],
    },
)
