from setuptools import find_packages, setup

package_name = 'vuf_controller'

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={package_name: ['py.typed', 'rules/*.yaml']},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="vuf-force developers",
    maintainer_email="dev@vuf-force.invalid",
    description='Fuzzy engine, variable universe, MRAC, impedance strategies (constant, VUF-MRAIC, FTSMC), IK and joint PID, and the impedance_controller and ik_pid nodes.',
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            'impedance_controller = vuf_controller.impedance_controller_node:main',
            'ik_pid = vuf_controller.ik_pid_node:main'
        ],
    },
)
