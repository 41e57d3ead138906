"""What many test modules share: paths, planted textures and surveys, MCAP bags, bench datasets, pages.

Tests import these as ``from support.surveys import make_survey`` (pytest puts
``tests/`` on the path); no test module imports another test module.
"""
