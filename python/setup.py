# The fccmesh Python binding: pure Python (ctypes over libfccmesh), numpy its one dependency.
# `pip install ./python` needs nothing from the network (setuptools and wheel from Debian).
from setuptools import setup

setup(
    name="fccmesh",
    version="0.1.0",
    description="Python client of the fccmesh live mesh daemon (ctypes over libfccmesh)",
    packages=["fccmesh"],
    python_requires=">=3.9",
    install_requires=["numpy"],
)
