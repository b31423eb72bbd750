import os
import pathlib
import sys

# The finite-difference harness (fdcheck.py) lives beside the tests.
sys.path.insert(0, str(pathlib.Path(__file__).parent))

# The session's meshes are cached in a folder of its own (the runs it starts inherit it), not in the
# user's cache: the suite then parses every mesh once, and leaves nothing behind. The shipped scenarios'
# runs (tests/shipped.py) are kept in another, which pytest-xdist's workers inherit too: each run is
# made once for the whole session, whichever worker needs it first.
for _var, _prefix in (("MEDVS_CACHE_DIR", "medvs-test-cache-"), ("MEDVS_SHIPPED_DIR", "medvs-shipped-")):
    if _var not in os.environ:
        import atexit
        import shutil
        import tempfile

        os.environ[_var] = tempfile.mkdtemp(prefix=_prefix)
        atexit.register(shutil.rmtree, os.environ[_var], True)


def blas_lines():
    """numpy's version and the BLAS it runs (library, version, kernel, threads), as lines of text.

    A regression float that differs elsewhere is read against these: OpenBLAS
    picks a kernel per CPU (``OPENBLAS_CORETYPE`` forces one), and kernels round
    differently.
    """
    import numpy

    try:
        from threadpoolctl import threadpool_info
    except ImportError:  # the test extra not installed: say so rather than stop the session
        return [f"numpy {numpy.__version__}; BLAS unknown (pip install threadpoolctl, or '.[test]')"]
    env = ", ".join(f"{k}={os.environ[k]}" for k in ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS",
                                                     "OMP_NUM_THREADS") if k in os.environ) or "none set"
    lines = [f"numpy {numpy.__version__}; BLAS environment: {env}"]
    for lib in threadpool_info():
        if lib.get("user_api") == "blas":
            lines.append(f"BLAS {lib.get('internal_api')} {lib.get('version')}, kernel "
                         f"{lib.get('architecture', '?')}, {lib.get('num_threads')} threads "
                         f"({pathlib.Path(lib.get('filepath', '?')).name})")
    return lines


def pytest_sessionstart(session):
    # Written whatever the verbosity (the README's command runs pytest -q): CI shows it first.
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        for line in blas_lines():
            reporter.write_line(line)
