"""`ilmshade bench --quick` runs and reports what it measured (timings are not asserted)."""

from click.testing import CliRunner
from PIL import Image

from ilmshade.bench import Table, median_time
from ilmshade.cli import main


def test_bench_quick_writes_report_and_plot(tmp_path):
    report, plot = tmp_path / "bench.md", tmp_path / "scaling.png"
    result = CliRunner().invoke(main, ["bench", "--quick", "--output", str(report), "--plot", str(plot)])
    assert result.exit_code == 0, result.output
    text = report.read_text()
    for title in ("Table 1", "Table 2", "Peers — ILM", "ilmshade SVF", "Scaling", "Ray kernels", "floor",
                  "Reduce the test points",
                  "Machine:"):
        assert title in text and title in result.output
    # The paper's numbers stand beside ours, and every row has a measured speed-up.
    assert "| 10,000 | 8 | 10 | 127 |" in text
    assert text.count("×") >= 8
    with Image.open(plot) as im:
        assert im.format == "PNG"
    # Existing outputs are kept without --overwrite.
    again = CliRunner().invoke(main, ["bench", "--quick", "--output", str(report)])
    assert again.exit_code != 0 and "--overwrite" in again.output
    assert report.read_text() == text


def test_bench_refuses_missing_folder(tmp_path):
    result = CliRunner().invoke(main, ["bench", "--quick", "--output", str(tmp_path / "no" / "b.md")])
    assert result.exit_code != 0 and "does not exist" in result.output


def test_table_markdown_and_median():
    table = Table("T", ["a", "b"], [[1, 2]], note="n")
    assert table.markdown() == "### T\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\nn\n"
    calls = []
    assert median_time(lambda: calls.append(1), repeats=3, warmup=2) >= 0
    assert len(calls) == 5


def test_bench_quick_render_table(tmp_path):
    report = tmp_path / "bench.md"
    result = CliRunner().invoke(main, ["bench", "--quick", "--render", "--output", str(report)])
    assert result.exit_code == 0, result.output
    assert "on/off" in report.read_text()
