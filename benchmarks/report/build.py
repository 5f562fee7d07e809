"""The whole report: the sections joined in SECTIONS order, and docs/benchmarks.md and .png written atomically."""
import os
import tempfile

from .cpp_tables import section_batches, section_controller, section_lie, section_scaling, section_single_pose
from .figure import make_plot
from .overview import section_history, section_machine, section_peak, section_title
from .profiles import section_profiles
from .python_tables import section_python
from .results import Results
from .targets import section_targets


SECTIONS = (section_title, section_machine, section_peak, section_targets, section_history, section_lie,
            section_single_pose, section_controller, section_scaling, section_batches, section_python,
            section_profiles)


def render(results):
    """The markdown of the report of a RESULTS dir (a path or a loaded Results)."""
    r = results if isinstance(results, Results) else Results(results)
    lines = []
    for section in SECTIONS:
        lines += section(r)
    return "\n".join(lines)


def _replace_atomically(path, write):
    """write(tmp_path) into a temporary file next to path, then rename it over path (keeping path's mode)."""
    d = os.path.dirname(os.path.abspath(path))
    base, ext = os.path.splitext(os.path.basename(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=ext, dir=d)  # same suffix: savefig picks the format by it
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, os.stat(path).st_mode & 0o7777 if os.path.exists(path) else 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def build_report(results, md_path, png_path):
    r = Results(results)
    text = render(r)

    def write_md(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text + "\n")

    _replace_atomically(md_path, write_md)
    _replace_atomically(png_path, lambda tmp: make_plot(r.cpp, r.native, r.py, tmp))
    return text
