"""Service commands of the ``navhealth`` CLI: serve, worker, migrate, demo, admin ...

``add_commands(sub)`` adds them to the main parser's subparsers (``navhealth.cli``).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

EXIT_BAD_INPUT = 2


def _settings() -> Any:
    from navhealth.config import get_settings

    return get_settings()


def _uow() -> Any:
    """A unit of work on the configured database (migrated)."""
    from contextlib import contextmanager

    from navhealth.all_models import import_models
    from navhealth.db import check_migrated, make_engine, make_sessionmaker

    @contextmanager
    def scope() -> Any:
        import_models()
        engine = make_engine(_settings().database_url)
        try:
            check_migrated(engine)
            with make_sessionmaker(engine).begin() as session:
                yield session
        finally:
            engine.dispose()

    return scope()


def _fail(msg: str) -> int:
    print(f"navhealth: {msg}", file=sys.stderr)
    return EXIT_BAD_INPUT


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from navhealth.db import (
        NotDurableError,
        NotMigratedError,
        check_durable,
        check_migrated,
        connect_errors,
        connect_problem,
        make_engine,
    )
    from navhealth.main import create_app

    settings = _settings()
    try:
        engine = make_engine(settings.database_url)
    except connect_errors() as exc:  # a malformed URL or a missing driver: one line
        return _fail(connect_problem(settings.database_url, exc))
    try:
        check_migrated(engine)
        check_durable(engine)
    except (NotMigratedError, NotDurableError) as exc:
        return _fail(str(exc))
    except connect_errors() as exc:  # unreachable, wrong credentials, no such database
        return _fail(connect_problem(settings.database_url, exc))
    finally:
        engine.dispose()
    uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level="info")
    return 0


def cmd_worker(args: argparse.Namespace) -> int:
    from navhealth.worker import run_celery_worker

    settings = _settings()
    run_celery_worker(settings, concurrency=args.concurrency)
    return 0


def cmd_migrate(args: argparse.Namespace) -> int:
    from navhealth.db import connect_errors, connect_problem, current_revision, make_engine, migrate

    settings = _settings()
    try:
        migrate(settings.database_url, args.revision)
        engine = make_engine(settings.database_url)
        try:
            print(f"database at migration {current_revision(engine)}")
        finally:
            engine.dispose()
    except connect_errors() as exc:  # one clear line, not a traceback
        return _fail(connect_problem(settings.database_url, exc))
    return 0


def _errors() -> tuple[type[Exception], ...]:
    from navhealth.db import NotMigratedError
    from navhealth.errors import NavHealthError

    return NavHealthError, NotMigratedError


def cmd_admin(args: argparse.Namespace) -> int:
    from navhealth.accounts import service

    try:
        with _uow() as s:
            if args.admin_command == "create-org":
                org = service.create_org(s, name=args.name)
                print(f"organisation {org.name}: {org.id}")
            elif args.admin_command == "create-user":
                org = service.get_org(s, name_or_id=args.org)
                password = sys.stdin.readline().rstrip("\n")
                user = service.create_user(
                    s, org=org, username=args.username, password=password, role=args.role
                )
                print(f"user {user.username} ({user.role}) in {org.name}: {user.id}")
            elif args.admin_command == "create-api-key":
                org = service.get_org(s, name_or_id=args.org)
                scopes = [x.strip() for x in args.scope.split(",") if x.strip()]
                row, key = service.create_api_key(s, org=org, name=args.name, scopes=scopes)
                print(
                    f"API key {row.id} ({','.join(row.scopes)}) for {org.name}; "
                    "shown once, store it now:"
                )
                print(key)
            elif args.admin_command == "revoke-api-key":
                row = service.revoke_api_key(s, key_id=args.id)
                print(f"API key {row.id} revoked")
            elif args.admin_command == "list-api-keys":
                org = service.get_org(s, name_or_id=args.org) if args.org else None
                for k in service.list_api_keys(s, org=org):
                    state = f"revoked {k.revoked_at:%Y-%m-%d}" if k.revoked_at else "active"
                    print(
                        f"{k.id}  nh_{k.prefix}_…  {k.org_id}  {k.name}  "
                        f"{','.join(k.scopes)}  {state}"
                    )
    except _errors() as exc:
        return _fail(str(exc))
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from navhealth.demo import seed_demo

    try:
        info = seed_demo(_settings(), flights=args.flights, analyze=not args.no_analyze)
    except _errors() as exc:
        return _fail(str(exc))
    print(info)
    return 0


def add_commands(sub: Any) -> None:
    """Add the service commands to ``navhealth``'s subparsers."""
    s = sub.add_parser(
        "serve",
        help="run the web service: REST API, dashboard and API docs",
        description="Serve the REST API (/api/v1, Authorization: Bearer <api key>), the "
        "dashboard (/, sign in with a user) and the API docs (/docs, /redoc; no CDN) with "
        "uvicorn. The database must be migrated (navhealth migrate). Analyses run in a "
        "process pool of this server (NAVHEALTH_QUEUE=local, the default) or in Celery "
        "workers (NAVHEALTH_QUEUE=celery: start them with navhealth worker). Settings come "
        "from NAVHEALTH_* variables (docs/operations.md).",
    )
    s.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    s.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    s.set_defaults(func=cmd_serve)

    w = sub.add_parser(
        "worker",
        help="run a Celery worker for analysis jobs (with NAVHEALTH_QUEUE=celery)",
        description="Consume analysis jobs from the Celery queue NAVHEALTH_CELERY_QUEUE on "
        "NAVHEALTH_BROKER_URL (Redis). Run it where the server has NAVHEALTH_QUEUE=celery, "
        "with the same NAVHEALTH_DATABASE_URL and NAVHEALTH_DATA_DIR (shared raw logs).",
    )
    w.add_argument("--concurrency", type=int, default=None, help="processes (default: CPUs)")
    w.set_defaults(func=cmd_worker)

    m = sub.add_parser("migrate", help="upgrade the database schema (NAVHEALTH_DATABASE_URL)")
    m.add_argument("--revision", default="head", help=argparse.SUPPRESS)
    m.set_defaults(func=cmd_migrate)

    d = sub.add_parser(
        "demo",
        help="seed a demo organisation, user, API key and flights",
        description="Create what is missing of the demo (idempotent): organisation demo, "
        "admin user demo / navhealth-demo, an upload+read API key kept in "
        "<data dir>/demo-credentials.txt (mode 600; printed each run), and up to 6 short "
        "demo flights. make run seeds the larger dashboard demo fleet instead.",
    )
    d.add_argument("--flights", type=int, default=3, help="short demo flights to upload (0-6)")
    d.add_argument("--no-analyze", action="store_true", help="upload only, do not analyse")
    d.set_defaults(func=cmd_demo)

    a = sub.add_parser("admin", help="organisations, users and API keys")
    asub = a.add_subparsers(dest="admin_command", metavar="ADMIN_COMMAND", required=True)
    x = asub.add_parser("create-org", help="create an organisation")
    x.add_argument("name")
    x = asub.add_parser("create-user", help="create a user (password read from stdin)")
    x.add_argument("--org", required=True, help="organisation name or id")
    x.add_argument("--username", required=True)
    x.add_argument("--role", required=True, choices=["viewer", "engineer", "admin"])
    x = asub.add_parser("create-api-key", help="create an API key (printed once, last line)")
    x.add_argument("--org", required=True)
    x.add_argument("--name", required=True)
    x.add_argument("--scope", default="upload,read", help="comma list of upload, read, metrics")
    x = asub.add_parser("revoke-api-key", help="revoke an API key by id")
    x.add_argument("id")
    x = asub.add_parser("list-api-keys", help="list API keys (never the keys themselves)")
    x.add_argument("--org", default=None)
    a.set_defaults(func=cmd_admin)
