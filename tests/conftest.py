import pytest


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    """Compile every numba kernel once, in this process, before any test starts a worker.

    numba's on-disk cache is not safe against several processes compiling the
    same function into it at once (numba issue 4807: the worker crashes); the
    tests start subprocesses, process pools and Dask workers, which then only
    load the finished cache.
    """
    import imaging
    import sim
    sim.warm_up()
    imaging.warm_up()
