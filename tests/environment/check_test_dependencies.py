"""Every Python module and tool the tests use comes from a Debian package that `make deps` installs.

On a fresh Debian 12 machine `make test` installs the Makefile's PACKAGES with
--no-install-recommends, so a module that only a Recommends pulls in (python3-pymodbus only
recommends python3-serial-asyncio) or that was installed by hand is missing there, and the tests
that need it fail with a cryptic ModuleNotFoundError deep inside a third-party package. This
check fails once, naming the Debian package:

1. it imports every module that a test script under tests/ imports (found by parsing them, not
   listed by hand), plus the modules the tests load indirectly (pyvisa's "@py" backend);
2. for every module then loaded (and every tool the tests start), it asks dpkg which package owns
   the file, and checks that this package is one of the Makefile's PACKAGES or reached from them
   through Depends/Pre-Depends (or part of every Debian system: Essential / Priority required).

Runs under /usr/bin/python3, the interpreter the tests use. Usage: check_test_dependencies.py
SOURCE_DIR
"""
import sys

# What the interpreter loads for every script (site, encodings, .pth hooks such as setuptools'
# _distutils_hack): not something the tests need.
STARTUP_MODULES = set(sys.modules)

import ast  # noqa: E402
import importlib  # noqa: E402
import os
import re  # noqa: E402
import subprocess  # noqa: E402

# Modules the tests load without an import statement of theirs.
INDIRECT_MODULES = {
    # pyvisa.ResourceManager("@py") loads the pyvisa-py backend by name (test_pyserial_meter.py);
    # its TCPIP SOCKET and ASRL sessions are what the tests open.
    "pyvisa_py": "pyvisa.ResourceManager('@py')",
    "pyvisa_py.tcpip": "pyvisa TCPIP::...::SOCKET resources",
    "pyvisa_py.serial": "pyvisa ASRL resources",
}

# Programs the tests start (the C++ tests run the Python peers with /usr/bin/python3, and
# std::system runs /bin/sh; the browser tests run Chromium under chromedriver).
TOOLS = ["/usr/bin/python3", "/bin/sh", "/usr/bin/chromium", "/usr/bin/chromedriver"]

# Where Debian's name differs from python3-<module with _ as ->.
DEBIAN_PACKAGE_OF_MODULE = {"serial": "python3-serial", "serial_asyncio": "python3-serial-asyncio"}


def debian_package_for(module):
    top = module.split(".")[0]
    return DEBIAN_PACKAGE_OF_MODULE.get(top, "python3-" + top.replace("_", "-").lower())


def test_scripts(source_dir):
    scripts = []
    for root, dirs, files in os.walk(os.path.join(source_dir, "tests")):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        scripts += [os.path.join(root, f) for f in sorted(files) if f.endswith(".py")]
    return scripts


def imported_modules(scripts):
    """{module: [script, ...]} for every import, at any depth (imports inside functions too)."""
    local = {os.path.splitext(os.path.basename(s))[0] for s in scripts}
    used = {}
    for script in scripts:
        with open(script, encoding="utf-8") as f:
            tree = ast.parse(f.read(), script)
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                # `from pyvisa import constants` may name a submodule: checked in main().
                names = [node.module] + [node.module + ":" + a.name for a in node.names]
            for name in names:
                if re.split(r"[.:]", name)[0] in local:
                    continue
                used.setdefault(name, []).append(os.path.relpath(script, SOURCE_DIR))
    return used


def makefile_packages(source_dir):
    with open(os.path.join(source_dir, "Makefile"), encoding="utf-8") as f:
        text = f.read().replace("\\\n", " ")
    m = re.search(r"^PACKAGES\s*:?=(.*)$", text, re.M)
    if not m:
        raise SystemExit("FAIL: no `PACKAGES :=` line in the Makefile")
    return set(m.group(1).split())


def installed_packages():
    """{package: (depends groups, provides)} of every installed package, Essential/required set."""
    out = subprocess.run(
        ["dpkg-query", "-W", "-f",
         "${db:Status-Status}\t${Package}\t${Essential}\t${Priority}\t${Pre-Depends}, ${Depends}"
         "\t${Provides}\n"],
        check=True, capture_output=True, text=True).stdout
    packages, base, provided_by = {}, set(), {}
    for line in out.splitlines():
        status, name, essential, priority, depends, provides = line.split("\t")
        if status != "installed":
            continue
        groups = []
        for group in depends.split(","):
            alternatives = [re.sub(r"\(.*?\)|:\w+", "", a).strip() for a in group.split("|")]
            alternatives = [a for a in alternatives if a]
            if alternatives:
                groups.append(alternatives)
        packages[name] = groups
        for p in provides.split(","):
            p = re.sub(r"\(.*?\)", "", p).strip()
            if p:
                provided_by.setdefault(p, []).append(name)
        if essential == "yes" or priority == "required":
            base.add(name)
    return packages, base, provided_by


def closure(roots, packages, provided_by):
    """Everything apt installs for `roots` with --no-install-recommends (first alternatives)."""
    seen, todo = set(), list(roots)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for alternatives in packages.get(name, []):
            first = alternatives[0]
            if first in packages:
                todo.append(first)
            elif first in provided_by:
                todo += provided_by[first]
            else:  # the first alternative is not here: whichever one is installed counts
                todo += [a for a in alternatives if a in packages]
    return seen


def owners(paths):
    """{path: package} for the files dpkg knows; files nobody owns are left out."""
    result = {}
    proc = subprocess.run(["dpkg", "-S"] + sorted(paths), capture_output=True, text=True)
    for line in proc.stdout.splitlines():
        if line.startswith("diversion ") or ": " not in line:
            continue
        package, path = line.split(": ", 1)
        package = package.split(",")[0].split(":")[0].strip()
        result[os.path.realpath(path)] = package
        result[path] = package
    return result


def main():
    failures = []
    scripts = test_scripts(SOURCE_DIR)
    used = imported_modules(scripts)
    for module, reason in INDIRECT_MODULES.items():
        used.setdefault(module, []).append(reason)
    print("%d test scripts import %d modules" % (len(scripts), len({m.partition(":")[0] for m in used})))

    missing = {}  # module nobody has -> the modules of the tests that need it
    for module in sorted(used):
        name, _, attribute = module.partition(":")
        try:
            loaded = importlib.import_module(name)
            if attribute and not hasattr(loaded, attribute):
                importlib.import_module(name + "." + attribute)
        except ModuleNotFoundError as e:
            missing.setdefault(e.name or name, set()).update(used[module])
        except Exception as e:  # noqa: BLE001 - any failure to import is the finding
            failures.append("%s (used by %s) fails to import: %s: %s"
                            % (name, ", ".join(sorted(set(used[module]))), type(e).__name__, e))
    for name, users in sorted(missing.items()):
        failures.append(
            "No module named '%s' (needed by %s): install the Debian package %s, and list it in "
            "the Makefile's PACKAGES" % (name, ", ".join(sorted(users)), debian_package_for(name)))

    files = {}
    for name, mod in list(sys.modules.items()):
        path = getattr(mod, "__file__", None)
        if name in STARTUP_MODULES:
            continue
        if not path or os.path.abspath(path).startswith(os.path.join(SOURCE_DIR, "")):
            continue
        files.setdefault(os.path.abspath(path), name)
    for tool in TOOLS:
        files[tool] = tool
    owned = owners(files)
    listed = makefile_packages(SOURCE_DIR)
    packages, base, provided_by = installed_packages()
    for p in sorted(listed - set(packages)):
        failures.append("the Makefile lists %s but it is not installed: run `make deps`" % p)
    reached = closure(listed | base, packages, provided_by)
    needed = {}
    for path, name in sorted(files.items()):
        package = owned.get(path) or owned.get(os.path.realpath(path))
        if package is None:
            failures.append("%s (%s) belongs to no Debian package (installed by hand, e.g. pip?): "
                            "the tests must use Debian's packages" % (name, path))
            continue
        needed.setdefault(package, []).append(name)
    for package, names in sorted(needed.items()):
        if package not in reached:
            failures.append(
                "%s provides %s, which the tests load, but the Makefile's PACKAGES neither list "
                "it nor pull it in through Depends (a Recommends is not installed with "
                "--no-install-recommends): add %s to PACKAGES"
                % (package, ", ".join(sorted(names)[:4]), package))
    print("%d files loaded or run by the tests, from %d Debian packages: %s"
          % (len(files), len(needed), " ".join(sorted(needed))))
    for f in failures:
        print("FAIL: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    SOURCE_DIR = os.path.abspath(sys.argv[1])
    sys.exit(main())
