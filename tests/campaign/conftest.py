"""Shared fixtures of the campaign tests: a local Dask cluster and the reference rows."""

from __future__ import annotations

import pytest
from campaign_helpers import SHORT, make_campaign


@pytest.fixture(scope="session")
def warm():
    """Compile (or load) the simulator once, so that every worker finds the cache."""
    import reachbot

    reachbot.simulate(SHORT)


@pytest.fixture(scope="session")
def client(warm):
    """A two-process local Dask cluster shared by the tests."""
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address="127.0.0.1:0", silence_logs=40)
    cl = Client(cluster)
    yield cl
    cl.close()
    cluster.close()


@pytest.fixture(scope="session")
def reference(tmp_path_factory, warm):
    """The campaign run the default way (a local cluster sized to the machine), uninterrupted."""
    folder = tmp_path_factory.mktemp("reference")
    report = make_campaign().run(folder)
    assert report.missing == 0 and report.failed == 0
    return report.table


@pytest.fixture(scope="session")
def app():
    """A Typer application with the ``study`` command group (the main one's stand-in)."""
    import typer

    from reachbot.campaign.cli import register

    app = typer.Typer(add_completion=False)

    @app.command()
    def run():
        """A stand-in for the main application's commands."""

    register(app)
    return app
