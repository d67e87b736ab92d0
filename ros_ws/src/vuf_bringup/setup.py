from setuptools import find_packages, setup

package_name = 'vuf_bringup'

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={package_name: ['py.typed', 'scenarios/*.yaml']},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="vuf-force developers",
    maintainer_email="dev@vuf-force.invalid",
    description='Orchestrator, scenarios, MCAP recorder, replay, analysis and figures, and the vuf command line.',
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            'mcap_recorder = vuf_bringup.mcap_recorder_node:main',
            'vuf = vuf_bringup.cli:main'
        ],
    },
)
