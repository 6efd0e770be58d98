"""What a row of the bad-input suite is made of.

A `Case` is one row: `Case(name, args, exit, message, files={...})`. `files` maps a path inside
the case folder to what it holds: a `str` or `bytes` (written as is), or a fixture below (a
callable given the absolute path). `args` and `env` may use `{d}` (the case folder) and `{src}`
(the repository root). `message` is a fragment (or a list of fragments) expected in stderr.
`may_create` lists the paths a case may create or change (default: none). `after(folder, proc)`
may check more and returns None or the problem."""
import json
import os
import shutil

SOURCE = os.getcwd()


class Case:
    def __init__(self, name, args, exit, message, files=None, env=None, may_create=(),
                 stream="stderr", stdin=None, timeout=60, cwd=None, after=None):
        self.name, self.args, self.exit, self.message = name, list(args), exit, message
        self.files, self.env, self.may_create = dict(files or {}), env, list(may_create)
        self.stream, self.stdin, self.timeout, self.cwd, self.after = (
            stream, stdin, timeout, cwd, after)
        self.module = ""

    def fragments(self):
        return [self.message] if isinstance(self.message, str) else list(self.message)

    def build(self, folder):
        for rel, content in self.files.items():
            path = os.path.join(folder, rel)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            if callable(content):
                content(path)
            else:
                with open(path, "wb") as f:
                    f.write(content.encode() if isinstance(content, str) else content)


# ---- fixtures: callables that make one path -------------------------------------------------

def copy(repo_path):
    """A copy of a file (or a folder) of the repository."""
    def make(path):
        src = os.path.join(SOURCE, repo_path)
        if os.path.isdir(src):
            shutil.copytree(src, path)
        else:
            shutil.copyfile(src, path)
    return make


def directory():
    return lambda path: os.makedirs(path, exist_ok=True)


def fifo():
    return lambda path: os.mkfifo(path)


def symlink(target):
    return lambda path: os.symlink(target, path)


def json_file(value):
    """A JSON file of a Python value."""
    def make(path):
        with open(path, "w") as f:
            json.dump(value, f, indent=1)
    return make


def edited_json(repo_path, edit):
    """A repository JSON file with `edit(value)` applied (edit changes it in place or returns a
    new value)."""
    def make(path):
        with open(os.path.join(SOURCE, repo_path)) as f:
            value = json.load(f)
        result = edit(value)
        with open(path, "w") as f:
            json.dump(value if result is None else result, f, indent=1)
    return make


def edited_text(repo_path, edit):
    """A repository text file with `edit(text)` -> new text applied."""
    def make(path):
        with open(os.path.join(SOURCE, repo_path), encoding="utf-8", errors="surrogateescape") as f:
            text = f.read()
        with open(path, "w", encoding="utf-8", errors="surrogateescape") as f:
            f.write(edit(text))
    return make


def nested_json(depth):
    """`[[[...]]]` nested `depth` deep."""
    return lambda path: open(path, "w").write("[" * depth + "]" * depth)


def session(name="s02"):
    """A copy of a shipped sample session folder (session.json, recording.lvm, truth.json)."""
    return copy(f"data/samples/{name}")


def demo_config(session_path="{d}/s/session.json", edit=None):
    """configs/demo.json with its session at `session_path` (`{d}` is filled in by build time:
    the fixture receives the absolute path and writes the folder of the file) and `edit` applied."""
    def make(path):
        with open(os.path.join(SOURCE, "configs/demo.json")) as f:
            value = json.load(f)
        value["sensor"]["session"] = session_path.replace("{d}", os.path.dirname(path))
        if edit:
            result = edit(value)
            value = value if result is None else result
        with open(path, "w") as f:
            json.dump(value, f, indent=1)
    return make
