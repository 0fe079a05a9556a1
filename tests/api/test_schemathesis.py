"""Issue 16 deliver 7: property-based requests from the app's own OpenAPI (schemathesis).

Every operation of ``/openapi.json`` gets generated requests (valid and invalid inputs) sent
over real HTTP to a live uvicorn server on a fresh SQLite database, authenticated with an
API key holding every scope (read, upload, metrics). Checked: no 5xx
(``not_a_server_error``); every response conforms to the documented schema of its status
(``response_schema_conformance``); its status is a documented one
(``status_code_conformance``); its content type is a documented one
(``content_type_conformance``). The profile (15 examples per operation in make test, positive and
negative generation, derandomized so a run is repeatable) takes about 45 s here;
``NAVHEALTH_FUZZ_EXAMPLES`` raises it for a longer soak.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

schemathesis = pytest.importorskip("schemathesis")
from hypothesis import HealthCheck, settings  # noqa: E402
from schemathesis.checks import not_a_server_error  # noqa: E402
from schemathesis.specs.openapi.checks import (  # noqa: E402
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from navhealth.main import create_app  # noqa: E402

from .helpers import make_org, new_database, service_settings  # noqa: E402
from .live import NullRunner, serve  # noqa: E402

EXAMPLES = int(os.environ.get("NAVHEALTH_FUZZ_EXAMPLES", "15"))  # make test; soak: more
CHECKS = [
    not_a_server_error,
    response_schema_conformance,
    status_code_conformance,
    content_type_conformance,
]


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """(base URL, API key, app) of a live server with one organisation and its key."""
    tmp = tmp_path_factory.mktemp("fuzz")
    url, drop = new_database("sqlite", tmp)
    settings_ = service_settings(url, tmp / "data", max_upload_mb=1.0)
    _, key = make_org(url, scopes=("read", "upload", "metrics"))
    app = create_app(settings_, runner=NullRunner())
    with serve(app) as base:
        yield base, key, app
    drop()


@schemathesis.serializer("application/zip")
def _zip_body(ctx, value):
    """Raw ZIP uploads: the generated binary string as the body."""
    return {"data": value if isinstance(value, bytes) else str(value).encode("utf-8", "replace")}


# the schema is the app's own (built without a database; schemathesis's lazy from_fixture
# loader does not run under pytest 9)
schema = schemathesis.openapi.from_dict(
    create_app(service_settings("sqlite://", Path("unused"))).openapi()
)


@schema.parametrize()
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    derandomize=True,
    database=None,  # no .hypothesis/ example database in the work tree
)
def test_openapi_contract(case, live):
    base, key, _ = live
    case.call_and_validate(
        base_url=base, headers={"Authorization": f"Bearer {key}"}, checks=CHECKS, timeout=30
    )
