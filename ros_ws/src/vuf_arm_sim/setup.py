from setuptools import find_packages, setup

package_name = 'vuf_arm_sim'

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={package_name: ['py.typed', 'urdf/*.urdf']},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="vuf-force developers",
    maintainer_email="dev@vuf-force.invalid",
    description='Table 2 arm model (URDF generator), Pinocchio dynamics, contact environments, F/T sensor model and the arm_sim node.',
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            'arm_sim = vuf_arm_sim.arm_sim_node:main'
        ],
    },
)
