"""Small scenario files for tests."""

from pathlib import Path


def scenario_text(name="t", start=(1.0, 1.0), goal=(9.0, 9.0), radius=0.3, obstacles=(),
                  time_limit=30.0, extra=""):
    lines = [f'name = "{name}"', "[robot]", f"start = [{start[0]}, {start[1]}]",
             f"goal = [{goal[0]}, {goal[1]}]", f"radius = {radius}", "[sim]",
             f"time_limit = {time_limit}", extra]
    for ob in obstacles:
        lines.append("[[obstacles]]")
        for key, value in ob.items():
            if isinstance(value, str):
                value = f'"{value}"'
            elif isinstance(value, bool):
                value = str(value).lower()
            elif isinstance(value, tuple | list):
                value = "[" + ", ".join(str(float(v)) for v in value) + "]"
            lines.append(f"{key} = {value}")
    return "\n".join(lines) + "\n"


def write_scenario(tmp_path: Path, filename="s.toml", **kw) -> Path:
    path = tmp_path / filename
    path.write_text(scenario_text(**kw))
    return path
