import warp as wp

wp.config.quiet = True
wp.init()

# The suite runs on two pytest-xdist workers, a test file each at a time (pyproject.toml: -n 2 --dist loadfile).
# The calibration loop's module is most of the suite's time (about two thirds, on its own pool of two processes):
# it goes first, so that the other files share the time it takes instead of following it.
LONGEST_FIRST = ("test_calibration.py",)


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        name = item.path.name
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)

    items.sort(key=rank)  # stable: the order within each file and among the others is kept
