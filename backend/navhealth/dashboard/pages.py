"""The dashboard's routes (DESIGN §7), gathered from the modules of each page.

``router`` includes, in order: static files and sign-in (:mod:`.auth_pages`), the fleet and
aircraft pages (:mod:`.aircraft_pages`), the unit page (:mod:`.unit_pages`), the flight page
(:mod:`.flight_pages`), upload and jobs (:mod:`.job_pages`), and administration
(:mod:`.admin_pages`). What they share (templates, the signed-in caller, the security
headers) is in :mod:`.web`.
"""

from __future__ import annotations

from fastapi import APIRouter

from . import admin_pages, aircraft_pages, auth_pages, flight_pages, job_pages, unit_pages

router = APIRouter(include_in_schema=False)
for _module in (auth_pages, aircraft_pages, unit_pages, flight_pages, job_pages, admin_pages):
    router.include_router(_module.router)
