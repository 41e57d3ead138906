"""The run's order: the few longest tests first, so that the workers of ``make test`` (``pytest -n``) end
together instead of one of them running a docs page alone at the end."""

LONGEST = ("test_docs_examples.py::test_page_runs_in_order_after_the_readme_set_up",)


def pytest_collection_modifyitems(items):
    items.sort(key=lambda item: not any(name in item.nodeid for name in LONGEST))
