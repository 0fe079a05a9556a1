"""Every domain's SQLAlchemy models, imported so that ``Base.metadata`` knows all tables.

Apart from :mod:`navhealth.db` on purpose: the models modules import ``db`` (for ``Base``), so
``db`` importing them back made the two a circle.
"""

from __future__ import annotations

from navhealth.db import Base


def import_models() -> type[Base]:
    """Import every domain's models; returns ``Base`` with the complete metadata."""
    import navhealth.accounts.models
    import navhealth.calibrations.models
    import navhealth.fleet.models
    import navhealth.flights.models  # noqa: F401

    return Base
