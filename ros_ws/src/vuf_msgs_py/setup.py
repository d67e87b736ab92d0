from setuptools import find_packages, setup

package_name = 'vuf_msgs_py'

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={package_name: ['py.typed']},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="vuf-force developers",
    maintainer_email="dev@vuf-force.invalid",
    description="Topic names, message types, QoS profiles, labelled-array layouts and rosbag2 schema helpers: the vuf-force graph's single source of truth.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            
        ],
    },
)
