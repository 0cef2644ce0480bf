#!/usr/bin/env python3
"""The documentation says only what the programs do: commands, flags and links (issue 20 item 7).

In README.md, docs/*.md and the Markdown files that belong to the user documentation
(config/README.md, config/WIRING.md, simulator/README.md):
- every `calbench SUBCOMMAND`, `calbenchd` and `calbench-sim` command written in code (a code
  span or a fenced block) names a subcommand that exists, and each of its --flags is one that
  the built program's `--help` (`calbench SUBCOMMAND --help`) lists;
- every other --flag, in code or in prose, is a flag of one of the three programs, unless it
  follows a program of another tool (make, cmake, apt-get, ...: FOREIGN_PROGRAMS) in the same
  command; the benchmarks' flags (bench_engine, bench_campaign) are the "--flag" literals of
  their sources;
and in every Markdown file of the repository, every relative link and image ([text](path),
[text](path#anchor), [text](#anchor)) names a file that exists, and every #anchor a heading of
that file (GitHub's anchors: lower case, punctuation dropped, spaces as hyphens, -1, -2 for
repeats); and the other way round, docs/cli.md mentions every subcommand and every flag that the
programs' --help lists.

Usage: check_docs.py --source-dir DIR --calbench BIN --calbenchd BIN --calbench-sim BIN
       [--command-files FILE ...] [--link-files FILE ...]
Exit 0 when nothing is wrong, else 1 with one line per problem, FILE:LINE: what is wrong.
Only the Python standard library.
"""
import argparse
import os
import re
import subprocess
import sys

OUR_PROGRAMS = ("calbench", "calbenchd", "calbench-sim")
# Programs whose flags are the "--flag" literals of their source (the benchmarks' own).
BENCH_PROGRAMS = {"bench_engine": "tests/integration/bench_engine.cpp",
                  "bench_campaign": "tests/integration/bench_campaign.cpp",
                  "bench_budget_coverage": "tests/calibration/bench_budget_coverage.cpp",
                  "bench_run_end": "tests/daemon/bench_run_end.cpp"}
# Other tools that the documentation shows with their own flags: their flags are not checked.
FOREIGN_PROGRAMS = {
    "apt", "apt-get", "bash", "cat", "cd", "chmod", "chromium", "clang-format", "cmake", "cp",
    "cpack", "ctest", "curl", "dmesg", "dpkg", "dpkg-deb", "dpkg-query", "echo", "export",
    "git", "grep", "heaptrack", "heaptrack_print", "id", "install", "journalctl", "kill", "ln",
    "ls", "make", "mkdir", "mktemp", "perf", "printf", "ps", "python3", "sed", "sleep", "ssh",
    "strace", "stty", "systemctl", "tail", "udevadm", "useradd", "usermod", "while",
}
# Words that stand before a command without being its program.
COMMAND_PREFIXES = {"sudo", "exec", "time", "do", "then", "nohup", "env"}

# The reference that documents every subcommand and flag of the three programs.
CLI_REFERENCE = "docs/cli.md"
DEFAULT_COMMAND_FILES = ["README.md", "docs/*.md", "config/README.md", "config/WIRING.md",
                         "simulator/README.md"]

FLAG = re.compile(r"(?<![\w-])--[A-Za-z0-9][A-Za-z0-9_-]*")
FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
REFERENCE_LINK = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+\"[^\"]*\")?\s*$")
# A command ends at a pipe, a list operator or a command substitution.
SEGMENT_SEPARATORS = re.compile(r"\s\|\s|\|\||&&|;|\s&(?=\s|$)|\$\(|`|\)\s*$")
ASSIGNMENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*=")


class Problems:
    def __init__(self):
        self.lines = []

    def add(self, path, line, message):
        self.lines.append("%s:%d: %s" % (path, line, message))


# --- the programs' help ----------------------------------------------------------------------

def run_help(argv):
    """The text of `argv --help` (stdout and stderr), or None when it exits non-zero."""
    try:
        done = subprocess.run(argv + ["--help"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if done.returncode != 0:
        return None
    return done.stdout.decode(errors="replace")


def help_flags(text):
    """The --flags of CLI11's option list: each option line's name column (the description,
    after two spaces, may mention other flags, which are not this command's)."""
    flags = set()
    for line in text.splitlines():
        if not re.match(r"^\s+-", line):
            continue
        names = re.split(r"\s{2,}", line.strip())[0]
        flags.update(FLAG.findall(names))
    return flags


def help_subcommands(text):
    subs, inside = set(), False
    for line in text.splitlines():
        if re.match(r"^\S.*:\s*$", line):
            inside = line.strip().lower().startswith("subcommands")
            continue
        if inside:
            m = re.match(r"^\s+([a-z][a-z0-9-]*)(\s|$)", line)
            if m:
                subs.add(m.group(1))
    return subs


class Programs:
    """What each program accepts, asked once from its --help."""

    def __init__(self, binaries, source_dir, problems):
        self.binaries = binaries
        self.source_dir = source_dir
        self.problems = problems
        self.top = {}      # program -> its top-level flags
        self.subs = {}     # program -> {subcommand: flags}
        self.bench = {}    # bench program -> flags in its source
        for name, path in binaries.items():
            text = run_help([path])
            if text is None:
                raise SystemExit("check_docs: `%s --help` failed: is it built?" % path)
            self.top[name] = help_flags(text)
            self.subs[name] = {}
            for sub in sorted(help_subcommands(text)):
                sub_text = run_help([path, sub])
                if sub_text is None:
                    raise SystemExit("check_docs: `%s %s --help` failed" % (path, sub))
                self.subs[name][sub] = help_flags(sub_text)
                # A subcommand's own subcommands (calbench dut add): known as "sub nested".
                for nested in sorted(help_subcommands(sub_text)):
                    nested_text = run_help([path, sub, nested])
                    if nested_text is None:
                        raise SystemExit("check_docs: `%s %s %s --help` failed" % (path, sub, nested))
                    self.subs[name]["%s %s" % (sub, nested)] = help_flags(nested_text)
        for name, relative in BENCH_PROGRAMS.items():
            try:
                with open(os.path.join(source_dir, relative), errors="replace") as f:
                    self.bench[name] = set(re.findall(r"\"(--[A-Za-z0-9][\w-]*)\"", f.read()))
            except OSError:
                self.bench[name] = None
        self.every_flag = set()
        for name in self.top:
            self.every_flag |= self.top[name]
            for flags in self.subs[name].values():
                self.every_flag |= flags
        for flags in self.bench.values():
            self.every_flag |= flags or set()


# --- reading Markdown ------------------------------------------------------------------------

def split_markdown(text):
    """(prose, fenced): prose is the text with every fenced block blanked (line numbers kept);
    fenced is [(line number, line)] of the lines inside fences."""
    prose_lines, fenced, inside = [], [], None
    for number, line in enumerate(text.split("\n"), 1):
        m = FENCE.match(line)
        if m and (inside is None or m.group(1) == inside):
            inside = None if inside else m.group(1)
            prose_lines.append("")
            continue
        if inside:
            fenced.append((number, line))
            prose_lines.append("")
        else:
            prose_lines.append(line)
    return "\n".join(prose_lines), fenced


def code_spans(prose):
    """[(line number, text)] of the inline code spans (a span may wrap over lines, not over a
    blank line)."""
    spans = []
    for m in re.finditer(r"(`+)(?!`)((?:(?!\n\s*\n).)+?)(?<!`)\1(?!`)", prose, re.S):
        spans.append((prose.count("\n", 0, m.start()) + 1, " ".join(m.group(2).split())))
    return spans


def without_code(prose):
    """The prose with its code spans blanked (line numbers kept)."""
    return re.sub(r"(`+)(?!`)((?:(?!\n\s*\n).)+?)(?<!`)\1(?!`)",
                  lambda m: re.sub(r"[^\n]", " ", m.group(0)), prose, flags=re.S)


def joined_fenced_lines(fenced):
    """Fenced lines with shell continuations (a trailing backslash) joined, comments cut."""
    out, pending, start, previous = [], "", None, None
    for number, line in fenced:
        text = re.sub(r"(^|\s)#.*$", "", line)
        follows, previous = previous is not None and number == previous + 1, number
        # A synopsis wrapped without a backslash: an indented line of options goes on.
        if follows and out and not pending and re.match(r"^\s+\[?--", text) \
                and FLAG.search(out[-1][1]):
            out[-1] = (out[-1][0], out[-1][1] + " " + text.strip())
            continue
        if start is None:
            start = number
        if text.rstrip().endswith("\\"):
            pending += text.rstrip()[:-1] + " "
            continue
        out.append((start, pending + text))
        pending, start = "", None
    if pending:
        out.append((start, pending))
    return out


# --- commands and flags ----------------------------------------------------------------------

def program_of(word):
    word = word.strip("\"'()[]")
    return os.path.basename(word) if word else ""


def check_command_text(path, line, text, programs, problems, stats):
    """Each flag belongs to the nearest program of ours before it in its command (with that
    program's subcommand, the word after it); a flag with none before it is checked against
    every flag of ours. A command that starts with another tool's program is not checked."""
    for segment in SEGMENT_SEPARATORS.split(text):
        words = segment.split()
        while words and (ASSIGNMENT.match(words[0]) or words[0] in COMMAND_PREFIXES):
            words = words[1:]
        if not words or program_of(words[0]) in FOREIGN_PROGRAMS:
            continue
        shown = segment.strip()
        context = None  # (what it is called in messages, the flags it accepts)
        i = 0
        while i < len(words):
            word = words[i]
            program = program_of(word)
            if program in OUR_PROGRAMS or program in BENCH_PROGRAMS:
                stats["commands"] += 1
                context = program_context(path, line, program, words[i + 1:], shown, programs,
                                          problems)
            for flag in FLAG.findall(word):
                stats["flags"] += 1
                if context is None:
                    if flag not in programs.every_flag:
                        problems.add(path, line, "%s is not a flag of %s (in `%s`)"
                                     % (flag, ", ".join(OUR_PROGRAMS), shown))
                elif context[1] is not None and flag not in context[1]:
                    problems.add(path, line, "%s is not a flag of `%s` (in `%s`)"
                                 % (flag, context[0], shown))
            i += 1


def program_context(path, line, program, args, shown, programs, problems):
    """(name, accepted flags) of `program args...`: its subcommand's when the first argument
    names one (a lower-case word that names none is an error), else the program's own. None as
    the flags: not checkable (reported already)."""
    if program in BENCH_PROGRAMS:
        known = programs.bench.get(program)
        if known is None:
            problems.add(path, line, "%s: its source %s is missing"
                         % (program, BENCH_PROGRAMS[program]))
        return (program, known)
    subs = programs.subs[program]
    first = args[0].strip("[]()'\",.:") if args else ""
    if subs and re.fullmatch(r"[a-z][a-z0-9-]*", first):
        if first not in subs:
            problems.add(path, line, "`%s %s`: %s has no subcommand %s (it has: %s)"
                         % (program, first, program, first, ", ".join(sorted(subs))))
            return (program, None)
        second = args[1].strip("[]()'\",.:") if len(args) > 1 else ""
        if "%s %s" % (first, second) in subs:
            # A nested subcommand also takes its parent's flags (CLI11's fallthrough).
            nested = "%s %s" % (first, second)
            return ("%s %s" % (program, nested), subs[nested] | subs[first] | programs.top[program])
        return ("%s %s" % (program, first), subs[first] | programs.top[program])
    return (program, programs.top[program])


def check_commands(path, text, programs, problems, stats):
    prose, fenced = split_markdown(text)
    for line, span in code_spans(prose):
        check_command_text(path, line, span, programs, problems, stats)
    for line, command in joined_fenced_lines(fenced):
        check_command_text(path, line, command, programs, problems, stats)
    rest = without_code(prose)
    for m in FLAG.finditer(rest):
        stats["flags"] += 1
        if m.group(0) not in programs.every_flag:
            problems.add(path, rest.count("\n", 0, m.start()) + 1,
                         "%s (in prose) is not a flag of %s"
                         % (m.group(0), ", ".join(OUR_PROGRAMS)))


# --- links and anchors -----------------------------------------------------------------------

def heading_anchors(text):
    """GitHub's anchors of the file's headings."""
    prose, _ = split_markdown(text)
    anchors, seen = set(), {}
    for line in prose.split("\n"):
        m = HEADING.match(line)
        if not m:
            continue
        title = m.group(2)
        title = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", title)  # links: their text
        title = re.sub(r"<[^>]+>", "", title)                      # inline HTML
        slug = re.sub(r"[^\w\- ]", "", title.replace("`", "").lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        anchors.add(slug if n == 0 else "%s-%d" % (slug, n))
    return anchors


def check_links(path, text, source_dir, problems, stats, anchor_cache):
    prose, _ = split_markdown(text)
    rest = without_code(prose)
    targets = [(rest.count("\n", 0, m.start()) + 1, m.group(1)) for m in LINK.finditer(rest)]
    for number, line in enumerate(rest.split("\n"), 1):
        m = REFERENCE_LINK.match(line)
        if m:
            targets.append((number, m.group(1)))
    here = os.path.dirname(os.path.join(source_dir, path))
    for line, target in targets:
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # http:, https:, mailto:
            continue
        stats["links"] += 1
        file_part, _, anchor = target.partition("#")
        resolved = os.path.normpath(os.path.join(here, file_part)) if file_part else \
            os.path.join(source_dir, path)
        if not os.path.exists(resolved):
            problems.add(path, line, "link to %s: %s does not exist"
                         % (target, os.path.relpath(resolved, source_dir)))
            continue
        if not anchor:
            continue
        if not resolved.endswith(".md") or os.path.isdir(resolved):
            problems.add(path, line, "link to %s: an anchor into a file that is not Markdown"
                         % target)
            continue
        if resolved not in anchor_cache:
            with open(resolved, errors="replace") as f:
                anchor_cache[resolved] = heading_anchors(f.read())
        if anchor not in anchor_cache[resolved]:
            problems.add(path, line, "link to %s: %s has no heading with the anchor #%s"
                         % (target, os.path.relpath(resolved, source_dir), anchor))


def check_reference_is_complete(source_dir, programs, problems):
    """The other way round: docs/cli.md names every subcommand and every flag that the programs'
    --help lists (when the repository has a docs/cli.md)."""
    path = os.path.join(source_dir, CLI_REFERENCE)
    if not os.path.exists(path):
        return
    with open(path, encoding="utf-8") as f:
        text = f.read()
    mentioned = set(FLAG.findall(text))
    for program in sorted(programs.top):
        missing = sorted(programs.top[program] - mentioned)
        for flag in missing:
            problems.add(CLI_REFERENCE, 0, "does not mention %s of `%s`" % (flag, program))
        for sub, flags in sorted(programs.subs[program].items()):
            if not re.search(r"\b%s %s\b" % (re.escape(program), re.escape(sub)), text):
                problems.add(CLI_REFERENCE, 0, "does not mention `%s %s`" % (program, sub))
            for flag in sorted(flags - mentioned - programs.top[program]):
                problems.add(CLI_REFERENCE, 0, "does not mention %s of `%s %s`"
                             % (flag, program, sub))


def markdown_files(source_dir):
    """Every .md file of the repository, build trees and hidden folders aside."""
    found = []
    for root, dirs, files in os.walk(source_dir):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and not d.startswith("build")
                         and d != "third_party"
                         and not os.path.exists(os.path.join(root, d, "CMakeCache.txt")))
        for f in sorted(files):
            if f.endswith(".md"):
                found.append(os.path.relpath(os.path.join(root, f), source_dir))
    return found


def expand(source_dir, patterns):
    import glob
    out = []
    for p in patterns:
        matches = sorted(glob.glob(os.path.join(source_dir, p)))
        out += [os.path.relpath(m, source_dir) for m in matches]
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--source-dir", required=True)
    parser.add_argument("--calbench", required=True)
    parser.add_argument("--calbenchd", required=True)
    parser.add_argument("--calbench-sim", required=True)
    parser.add_argument("--command-files", nargs="*", default=None,
                        help="files whose commands and flags are checked (globs, relative to "
                             "the source dir; default: %s)" % " ".join(DEFAULT_COMMAND_FILES))
    parser.add_argument("--link-files", nargs="*", default=None,
                        help="files whose links are checked (default: every .md file)")
    args = parser.parse_args(argv)
    source_dir = os.path.abspath(args.source_dir)
    problems = Problems()
    programs = Programs({"calbench": args.calbench, "calbenchd": args.calbenchd,
                         "calbench-sim": args.calbench_sim}, source_dir, problems)
    command_files = expand(source_dir, args.command_files or DEFAULT_COMMAND_FILES)
    link_files = expand(source_dir, args.link_files) if args.link_files else \
        markdown_files(source_dir)
    stats = {"commands": 0, "flags": 0, "links": 0}
    anchor_cache = {}
    for path in sorted(set(command_files) | set(link_files)):
        try:
            with open(os.path.join(source_dir, path), encoding="utf-8") as f:
                text = f.read()
        except OSError as e:
            problems.add(path, 0, "cannot read it: %s" % e)
            continue
        if path in command_files:
            check_commands(path, text, programs, problems, stats)
        if path in link_files:
            check_links(path, text, source_dir, problems, stats, anchor_cache)
    check_reference_is_complete(source_dir, programs, problems)
    print("checked %d commands and %d flags in %d files, %d links in %d files"
          % (stats["commands"], stats["flags"], len(command_files), stats["links"],
             len(link_files)))
    def where(line):
        path, number, _ = line.split(":", 2)
        return path, int(number)
    for line in sorted(problems.lines, key=where):
        print(line)
    if problems.lines:
        print("%d problems" % len(problems.lines))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
