# SPDX-License-Identifier: Apache-2.0
"""The Docker image and compose files, checked without a Docker engine.

docker/Dockerfile and docker/compose.yaml are parsed (dockerfile-parse, PyYAML) and everything
they name is looked up in the repository: the base image, the files they copy, the scripts
they run, the make targets they call (against the Makefile's own rules), the user they run as,
the console scripts, parameter files, message types and topics of the compose services.
"""

import ast
import fnmatch
import json
import re
import shlex
from pathlib import Path

import pytest
import yaml
from dockerfile_parse import DockerfileParser

REPO = Path(__file__).resolve().parents[2]
DOCKERFILE = REPO / "docker" / "Dockerfile"
COMPOSE = REPO / "docker" / "compose.yaml"
DOCKERIGNORE = REPO / ".dockerignore"
MAKEFILE = REPO / "Makefile"
SETUP_PY = REPO / "ros_ws" / "src" / "ffm_dynamics" / "setup.py"
MSG_DIR = REPO / "ros_ws" / "src" / "ffm_dynamics_msgs" / "msg"
NODE_PY = REPO / "ros_ws" / "src" / "ffm_dynamics" / "ffm_dynamics" / "nodes" / "dynamics_node.py"
SERVICES = ("sim", "dynamics", "monitor")
# Host build outputs that must not reach the image (it makes its own).
MUST_IGNORE = (".venv", "ros_ws/build", "ros_ws/install", "ros_ws/log", "demo_output")


# -- parsing helpers -----------------------------------------------------------------------

def instructions():
    """(instruction, value) of every Dockerfile instruction, comments left out."""
    parser = DockerfileParser(path=str(DOCKERFILE))
    return [(i["instruction"], i["value"]) for i in parser.structure
            if i["instruction"] != "COMMENT"]


def exec_or_shell(value):
    """An ENTRYPOINT/CMD value as a list of words (JSON exec form or shell form)."""
    value = value.strip()
    if value.startswith("["):
        return json.loads(value)
    return shlex.split(value)


def copy_sources_and_dest(value):
    """(sources, destination) of a COPY/ADD value, flags (--chown, --chmod...) removed."""
    value = value.strip()
    words = json.loads(value) if value.startswith("[") else shlex.split(value)
    words = [w for w in words if not w.startswith("--")]
    assert len(words) >= 2, f"COPY/ADD without source and destination: {value!r}"
    return words[:-1], words[-1]


def workdir_at(index, instrs):
    """The WORKDIR in force at instruction `index`."""
    workdir = "/"
    for name, value in instrs[:index]:
        if name == "WORKDIR":
            workdir = str(Path(workdir, value.strip()))
    return workdir


def copied_root(instrs):
    """The image folder into which the whole build context is copied (`COPY . <dest>`)."""
    roots = []
    for i, (name, value) in enumerate(instrs):
        if name in ("COPY", "ADD"):
            sources, dest = copy_sources_and_dest(value)
            if any(s.rstrip("/") in (".", "./") for s in sources):
                roots.append(str(Path(workdir_at(i, instrs), dest)))
    assert len(roots) == 1, f"expected one COPY of the whole context, got {roots}"
    return roots[0]


def compose():
    return yaml.safe_load(COMPOSE.read_text())


def build_context():
    """The build context the compose file names, as a path on this machine."""
    build = compose()["services"]["sim"]["build"]
    return (COMPOSE.parent / build["context"]).resolve()


def make_targets():
    """Explicit targets of the Makefile's rules (not variables, not pattern or special rules)."""
    targets = set()
    for line in MAKEFILE.read_text().splitlines():
        if not line or line[0] in " \t#":
            continue
        match = re.match(r"^([^:=#]+?)\s*::?(?!=)", line)
        if match and not re.match(r"^[^:]*[?+:!]?=", line.split(":", 1)[0] + ":"):
            for target in match.group(1).split():
                if not target.startswith(".") and "$" not in target and "%" not in target:
                    targets.add(target)
    return targets


def shell_commands(text):
    """The simple commands of a shell line, as word lists (split at && || ; | and newlines)."""
    lexer = shlex.shlex(text, posix=True, punctuation_chars=True)
    lexer.whitespace_split = True
    commands, current = [], []
    for token in lexer:
        if token and set(token) <= set("&|;()\n"):
            commands.append(current)
            current = []
        else:
            current.append(token)
    commands.append(current)
    return [c for c in commands if c]


def make_calls(text):
    """Targets of every command `make [-opts] [VAR=value] TARGET...` in a shell line."""
    calls = []
    for words in shell_commands(text):
        while words and re.match(r"^[A-Za-z_]\w*=", words[0]):   # VAR=value make ...
            words = words[1:]
        if words and Path(words[0]).name == "make":
            calls += [w for w in words[1:] if not w.startswith("-") and "=" not in w]
    return calls


def dockerignore_patterns():
    lines = DOCKERIGNORE.read_text().splitlines()
    return [ln.strip().rstrip("/") for ln in lines if ln.strip() and not ln.startswith("#")]


def ignored(rel, patterns):
    """Whether the repository path `rel` is excluded by .dockerignore (simplified rules:
    a pattern excludes what it matches and everything below it; `!` re-includes)."""
    parts = Path(rel).parts
    result = False
    for pattern in patterns:
        negate = pattern.startswith("!")
        pat = pattern[1:] if negate else pattern
        prefixes = ["/".join(parts[:k]) for k in range(1, len(parts) + 1)]
        hit = any(fnmatch.fnmatch(p, pat) or
                  (pat.startswith("**/") and fnmatch.fnmatch(Path(p).name, pat[3:]))
                  for p in prefixes)
        if hit:
            result = not negate
    return result


def console_scripts():
    """Console script names declared in setup.py's entry_points (read with ast, not run)."""
    tree = ast.parse(SETUP_PY.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "entry_points":
            entry_points = ast.literal_eval(node.value)
            return {spec.split("=")[0].strip() for spec in entry_points["console_scripts"]}
    raise AssertionError("setup.py declares no entry_points")


def package_name():
    tree = ast.parse(SETUP_PY.read_text())
    for node in ast.walk(tree):
        if (isinstance(node, ast.Assign) and len(node.targets) == 1
                and getattr(node.targets[0], "id", None) == "PACKAGE"):
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py: no PACKAGE = '...'")


def in_repo(path_in_image, root):
    """The repository path of an image path under the copied workspace, else None."""
    path = Path(path_in_image)
    if not path.is_absolute():
        return REPO / path
    try:
        return REPO / path.relative_to(root)
    except ValueError:
        return None


def service_commands():
    services = compose()["services"]
    return {name: [str(w) for w in services[name]["command"]] for name in SERVICES}


def ros2_run(command):
    """(package, executable, rest) of a `... ros2 run PKG EXE ...` command, else None."""
    for k in range(len(command) - 3):
        if command[k] == "ros2" and command[k + 1] == "run":
            return command[k + 2], command[k + 3], command[k + 4:]
    return None


# -- the Dockerfile -----------------------------------------------------------------------

def test_base_image_is_ros_jazzy():
    froms = [v.split()[0] for n, v in instructions() if n == "FROM"]
    assert froms, "no FROM"
    assert froms[0] == "ros:jazzy", froms
    assert DockerfileParser(path=str(DOCKERFILE)).baseimage == "ros:jazzy"


def test_compose_builds_this_dockerfile_from_the_repository_root():
    build = compose()["services"]["sim"]["build"]
    assert build_context() == REPO
    assert (build_context() / build["dockerfile"]).resolve() == DOCKERFILE


def test_every_copied_file_exists_and_is_not_dockerignored():
    instrs = instructions()
    patterns = dockerignore_patterns()
    copies = [(n, v) for n, v in instrs if n in ("COPY", "ADD")]
    assert copies, "the Dockerfile copies nothing"
    for name, value in copies:
        assert "--from" not in value, f"{name} from another stage: {value}"
        sources, _ = copy_sources_and_dest(value)
        for source in sources:
            assert not re.match(r"^[a-z]+://", source), f"{name} of a URL: {source}"
            path = build_context() / source
            assert path.exists(), f"{name} {source}: no such file in the build context"
            rel = path.resolve().relative_to(build_context())
            if str(rel) != ".":
                assert not ignored(str(rel), patterns), f"{source} is excluded by .dockerignore"


def test_copies_keep_the_repository_layout():
    """Each COPY puts its sources where they are in the repository, under one root, so
    relative symlinks (config -> ros_ws/src/ffm_dynamics/config) and the Makefile's
    relative paths hold in the image."""
    instrs = instructions()
    root = Path(copied_root(instrs))
    for i, (name, value) in enumerate(instrs):
        if name not in ("COPY", "ADD"):
            continue
        sources, dest = copy_sources_and_dest(value)
        dest_path = Path(workdir_at(i, instrs), dest)
        into_folder = dest.endswith("/") or len(sources) > 1
        for source in sources:
            src = build_context() / source
            # Docker: a folder's contents land at the destination; a file lands in it (trailing
            # slash or several sources) or at it.
            if src.is_dir():
                landed = dest_path
            else:
                landed = dest_path / src.name if into_folder else dest_path
            expected = root / src.resolve().relative_to(build_context())
            assert landed == expected, (
                f"{name} {source} lands at {landed}, not at its repository place {expected}")


def test_symlinks_in_the_context_resolve_inside_it():
    patterns = dockerignore_patterns()
    for path in (REPO / "ros_ws" / "src").rglob("*"):
        if path.is_symlink():
            target = path.resolve()
            assert target.exists(), f"{path}: dangling symlink"
            rel = target.relative_to(REPO)
            assert not ignored(str(rel), patterns), f"{path} -> {rel}: target dockerignored"


def test_dockerignore_keeps_host_build_outputs_out():
    patterns = dockerignore_patterns()
    for rel in MUST_IGNORE:
        assert ignored(rel, patterns), f".dockerignore does not exclude {rel}"
    for rel in ("Makefile", "env.sh", "requirements.txt", "tools/setup_venv.sh",
                "ros_ws/src/ffm_dynamics/setup.py", "config/ffm_dynamics.yaml",
                "tests/conftest.py", "pytest.ini", "docker/entrypoint.sh"):
        assert (REPO / rel).exists(), rel
        assert not ignored(rel, patterns), f".dockerignore excludes {rel}, which the image needs"


def test_make_targets_called_exist():
    targets = make_targets()
    assert {"setup", "build", "test", "demo"} <= targets, targets
    called = []
    for name, value in instructions():
        if name in ("RUN", "CMD", "ENTRYPOINT"):
            text = (" ".join(exec_or_shell(value)) if value.strip().startswith("[")
                    else value)
            called += make_calls(text)
    for command in service_commands().values():
        called += make_calls(shlex.join(command))
    assert "build" in called, "the Dockerfile does not run `make build`"
    for target in called:
        assert target in targets, f"`make {target}`: no such target in the Makefile"


def test_the_image_is_built_by_the_makefile_not_a_second_recipe():
    for name, value in instructions():
        if name == "RUN":
            assert "colcon build" not in value, "colcon build outside the Makefile"
            assert not re.search(r"pip3? install", value), "pip install outside the Makefile"
            assert "setup_venv.sh" not in value, "setup_venv.sh called around the Makefile"


def test_scripts_run_exist():
    instrs = instructions()
    root = copied_root(instrs)
    script = re.compile(r"(?:^|[\s;&|(])((?:\.{0,2}/)?[\w./-]+\.(?:sh|py|bash))(?=$|[\s;&|)])")
    for name, value in instrs:
        if name != "RUN":
            continue
        for match in script.finditer(value):
            repo_path = in_repo(match.group(1), root)
            if repo_path is None:      # a system file (/opt/ros/jazzy/setup.bash...)
                continue
            assert repo_path.is_file(), f"RUN uses {match.group(1)}: not in the repository"


def test_entrypoint_exists_sources_the_workspace_and_execs():
    instrs = instructions()
    root = copied_root(instrs)
    entry = [exec_or_shell(v) for n, v in instrs if n == "ENTRYPOINT"]
    assert entry, "no ENTRYPOINT"
    words = entry[-1]
    scripts = [w for w in words if w.endswith(".sh")]
    assert scripts, f"ENTRYPOINT runs no script: {words}"
    script = in_repo(scripts[0], root)
    assert script is not None and script.is_file(), f"{scripts[0]}: not in the repository"
    text = script.read_text()
    if words[0] == scripts[0]:        # run directly: needs its exec bit
        assert script.stat().st_mode & 0o111, f"{script} is not executable"
    sourced = re.findall(r"^\s*(?:source|\.)\s+(\S+)", text, re.MULTILINE)
    assert sourced, f"{script} sources nothing"
    for path in sourced:
        repo_path = in_repo(path.strip("\"'"), root)
        assert repo_path is not None and repo_path.is_file(), f"{script} sources {path}"
    assert any(in_repo(p.strip("\"'"), root) == REPO / "env.sh" for p in sourced), \
        f"{script} does not source env.sh"
    assert re.search(r'^\s*exec "\$@"\s*$', text, re.MULTILINE), f'{script}: no exec "$@"'


def test_runs_as_a_non_root_user_who_owns_the_workspace():
    instrs = instructions()
    users = [(i, v.strip()) for i, (n, v) in enumerate(instrs) if n == "USER"]
    assert users, "no USER: the image would run as root"
    last = users[-1][1].split(":")[0]
    assert last not in ("root", "0"), f"USER {last}"
    first_user = users[0][0]
    for i, (name, value) in enumerate(instrs):
        if name == "RUN" and make_calls(value):
            assert i > first_user, f"`{value[:40]}` runs as root"
        if name in ("COPY", "ADD") and i > first_user:
            assert "--chown" in value, f"{name} {value}: files owned by root in the workspace"


# -- the compose file ---------------------------------------------------------------------

def test_services_share_one_image_and_one_build():
    services = compose()["services"]
    assert set(SERVICES) <= set(services), sorted(services)
    images = {services[s].get("image") for s in SERVICES}
    assert len(images) == 1 and None not in images, images
    builds = [services[s].get("build") for s in SERVICES]
    for build in builds:
        assert build == builds[0], f"services build differently: {builds}"


def test_services_are_on_one_domain_with_discovery_between_containers():
    services = compose()["services"]
    envs = []
    for name in SERVICES:
        env = services[name].get("environment", {})
        if isinstance(env, list):
            env = dict(item.split("=", 1) for item in env)
        envs.append(env)
        assert env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "SUBNET", (
            f"{name}: env.sh would keep discovery on the container's own localhost")
        assert "ROS_DOMAIN_ID" in env, f"{name}: no ROS_DOMAIN_ID"
    assert len({str(e["ROS_DOMAIN_ID"]) for e in envs}) == 1, "services on different domains"
    modes = {services[s].get("network_mode", "default") for s in SERVICES}
    assert len(modes) == 1, f"services on different networks: {modes}"
    if modes != {"host"}:
        nets = {json.dumps(services[s].get("networks"), sort_keys=True) for s in SERVICES}
        assert len(nets) == 1, f"services on different networks: {nets}"


def test_nodes_run_are_declared_console_scripts_with_existing_config():
    scripts = console_scripts()
    package = package_name()
    commands = service_commands()
    expected = {"sim": "sim_node", "dynamics": "dynamics_node"}
    for service, executable in expected.items():
        run = ros2_run(commands[service])
        assert run, f"{service}: not a `ros2 run` command: {commands[service]}"
        pkg, exe, rest = run
        assert pkg == package, f"{service}: package {pkg}, setup.py says {package}"
        assert exe == executable and exe in scripts, f"{service}: {exe} not in {scripts}"
        assert "--params-file" in rest, f"{service}: no parameter file"
        params = Path(rest[rest.index("--params-file") + 1])
        assert not params.is_absolute() and (REPO / params).is_file(), (
            f"{service}: {params} is not a repository file (relative to the workdir)")
    dyn = commands["dynamics"]
    assert dyn[dyn.index("--params-file") + 1] == "config/ffm_dynamics.yaml"


def test_monitor_echoes_one_message_of_the_dynamics_node():
    command = service_commands()["monitor"]
    assert "ros2" in command, command
    k = command.index("ros2")
    assert command[k + 1:k + 3] == ["topic", "echo"], command
    assert "--once" in command or "--times" in command, "monitor is not one-shot"
    args = [w for w in command[k + 3:] if not w.startswith("-")]
    # drop values of --qos-* options
    for opt in ("--qos-reliability", "--qos-durability", "--qos-depth", "--qos-history",
                "--qos-profile", "--times", "-t"):
        if opt in command:
            args.remove(command[command.index(opt) + 1])
    topic, msg_type = args[:2]
    node = NODE_PY.read_text()
    node_name = re.search(r"super\(\).__init__\('([^']+)'", node).group(1)
    relative = topic.rsplit("/", 1)[-1]
    assert topic == f"/{node_name}/{relative}", f"{topic}: not a topic of node {node_name}"
    assert f"'~/{relative}'" in node, f"the node does not publish ~/{relative}"
    pkg, kind, name = msg_type.split("/")
    assert kind == "msg" and pkg == "ffm_dynamics_msgs", msg_type
    assert (MSG_DIR / f"{name}.msg").is_file(), msg_type
    depends = compose()["services"]["monitor"].get("depends_on", [])
    assert "dynamics" in depends, "monitor does not wait for the dynamics service"


@pytest.mark.parametrize("service", SERVICES)
def test_service_commands_are_found_in_the_image(service):
    """The first word of each command is a program the image has (coreutils, ros2, make) or a
    repository script."""
    word = service_commands()[service][0]
    assert word in ("ros2", "make", "timeout", "bash") or (REPO / word).is_file(), word
