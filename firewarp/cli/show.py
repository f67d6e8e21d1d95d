"""`firewarp show`: look at one problem, its recorded paths and what FIRE retrieves for it."""

from __future__ import annotations

from pathlib import Path

import click

from .options import BACKENDS, device_callback, fail, fetch_robot, load_problem_or_fail, make_checker, \
    select_problems_or_fail, sensed_backend


@click.command()
@click.option("--problems", "problems_dir", required=True, type=click.Path(path_type=Path),
              help="Directory of MBM sceneNNNN.yaml/requestNNNN.yaml pairs.")
@click.option("--id", "problem_id", required=True, type=click.IntRange(min=0), help="The problem to show.")
@click.option("--results", "results", multiple=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Results file of 'firewarp plan' whose path for the problem is drawn (repeat to compare paths).")
@click.option("--db", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Experience database ('firewarp mine'): draw the critical samples retrieved for the problem.")
@click.option("--model", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Encoder checkpoint ('firewarp train') for --sampler fire.")
@click.option("--sampler", type=click.Choice(["fire", "flame", "static"]), default=None,
              help="Which retrieval --db feeds. Default: fire with --model, flame for a FLAME database "
                   "('mine --flame'), else static.")
@click.option("--sensed", is_flag=True,
              help="Draw (and check against) the depth cameras' cloud scene_sensedNNNN.npy instead of the obstacles.")
@click.option("--occupancy", is_flag=True,
              help="Draw the 2 cm occupancy grid's surface voxels (what FIRE and the voxels backend see).")
@click.option("--backend", type=click.Choice(BACKENDS), default=None,
              help="Collision backend that explains an invalid start or goal. Default: voxels with --sensed, "
                   "else primitives.")
@click.option("--device", default=None, callback=device_callback, help="Warp device; default: CUDA if present.")
@click.option("--html", "html_out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write one self-contained HTML file (opens offline: drag to rotate, shift-drag to pan, "
                   "wheel to zoom, a scrubber per path).")
@click.option("--png", "png_out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write a still image (start, goal, a few frames of the first path).")
@click.option("--port", type=click.IntRange(0, 65535), default=None,
              help="Serve the live viewer on this port (0: any free one; a busy one: the next free). Default: "
                   "8080, and only when neither --html nor --png is given.")
@click.option("--host", default="127.0.0.1", show_default=True, help="Address the live viewer listens on.")
def show(problems_dir: Path, problem_id: int, results: tuple[Path, ...], db, model, sampler, sensed: bool,
         occupancy: bool, backend, device, html_out, png_out, port, host: str) -> None:
    """Draw one problem: the workspace, the Fetch as its collision spheres (firewarp packages no robot
    meshes), start and goal with the links in collision in red when invalid, each --results path
    animated, and what FIRE retrieves (--db). Writes --html and/or --png, or serves a live viewer in
    the browser (viser, the 'viz' extra) until Ctrl-C."""
    backend = sensed_backend(sensed, backend or ("voxels" if sensed else "primitives"))
    retrieval = _retrieval_request(db, model, sampler)
    for out, what in ((html_out, "--html"), (png_out, "--png")):
        if out is not None and out.is_dir():
            raise fail(f"{what} {out} is a directory")
    live = port is not None or (html_out is None and png_out is None)
    if live:
        try:
            import viser  # noqa: F401  (checked before any work: the live viewer's only dependency)
        except ImportError:
            raise fail("the live viewer needs viser: pip install 'firewarp[viz]' (or write --html/--png)") from None
    for file in results:
        if not file.is_file():
            raise fail(f"--results {file} does not exist")

    from ..viz.sources import problem_view

    files = select_problems_or_fail(problems_dir, {problem_id})[0]
    robot = fetch_robot()
    problem = load_problem_or_fail(files, robot, sensed)
    checker = make_checker(robot, problem.scene, backend, device)
    title = f"{problems_dir.resolve().name} problem {problem_id}" + (" (sensed cloud)" if sensed else "")
    try:
        view = problem_view(robot, problem, checker, results, retrieval, occupancy, title)
    except (OSError, ValueError) as exc:
        raise fail(str(exc)) from None
    for line in view.notes:
        click.echo(line, err=True)
    for what, pose in (("start", view.start), ("goal", view.goal)):
        if pose.reasons:
            click.echo(f"{what} invalid: {', '.join(pose.reasons)}", err=True)

    if html_out is not None:
        from ..viz.html import write_html

        _write(lambda: write_html(view, html_out), html_out)
    if png_out is not None:
        from ..viz.png import render_png

        _write(lambda: render_png(view, png_out), png_out)
    if live:
        from ..viz.live import serve

        port = 8080 if port is None else port
        try:
            viewer = serve(view, host, port)
        except OSError as exc:
            raise fail(f"cannot serve on {host}:{port}: {exc}") from None
        click.echo(f"viewer: {viewer.url}  (Ctrl-C to stop)")
        viewer.wait()


def _retrieval_request(db, model, sampler):
    from ..viz.sources import RetrievalRequest

    if db is None:
        if model is not None or sampler is not None:
            raise click.BadParameter("--model and --sampler draw a retrieval, which needs --db", param_hint="--db")
        return None
    if sampler == "fire" and model is None:
        raise click.BadParameter("--sampler fire needs --model", param_hint="--model")
    for path, what in ((db, "--db"), (model, "--model")):
        if path is not None and not path.is_file():
            raise fail(f"{what} {path} does not exist")
    kind = sampler or ("fire" if model is not None else "flame" if _is_flame(db) else "static")
    return RetrievalRequest(kind, str(db), None if model is None else str(model))


def _is_flame(db: Path) -> bool:
    """Whether --db is FLAME's database ('mine --flame'); an unreadable one fails with one line."""
    from ..fire.database import DatabaseFormatError, FireDatabase

    try:
        return bool(FireDatabase.load(db).meta.get("flame"))
    except (DatabaseFormatError, OSError, ValueError) as exc:
        raise fail(f"cannot read --db {db}: {exc}") from None


def _write(write, path: Path) -> None:
    try:
        write()
    except OSError as exc:
        raise fail(f"cannot write {path}: {exc}") from None
    click.echo(f"wrote {path}")
