# Helpers for scripts/setup.sh (sourced, not run): read the machine's own Debian apt sources,
# so that the bookworm-backports entry uses the mirror this machine is already configured
# for (a fixed public address may be unreachable or not allowed here).
#
#   debian_mirror [APT_DIR] [SUITE]   print the URI of the first enabled `deb` entry of SUITE
#                                     (default bookworm) with the `main` component, from
#                                     APT_DIR/sources.list, sources.list.d/*.list (one-line
#                                     format) and sources.list.d/*.sources (deb822); status 1
#                                     and no output when there is none
#   has_backports [APT_DIR] [SUITE]   status 0 when a SUITE-backports entry is configured
#
# APT_DIR defaults to /etc/apt; tests point it at sample files.

debian_mirror() {
  local dir="${1:-/etc/apt}" suite="${2:-bookworm}" f uri
  local -a files=()
  if [ -f "$dir/sources.list" ]; then files+=("$dir/sources.list"); fi
  for f in "$dir"/sources.list.d/*.list; do if [ -f "$f" ]; then files+=("$f"); fi; done
  if [ "${#files[@]}" -gt 0 ]; then
    # one-line format: deb [options] URI SUITE COMPONENT...; the options may hold spaces
    uri=$(awk -v suite="$suite" '
      { sub(/#.*/, "") }
      $1 != "deb" { next }
      {
        line = $0
        sub(/^[ \t]*deb[ \t]+/, "", line)
        if (line ~ /^\[/) { sub(/^\[[^]]*\][ \t]*/, "", line) }
        n = split(line, w, /[ \t]+/)
        if (n < 3 || w[2] != suite || w[1] ~ /^cdrom:/) next
        for (i = 3; i <= n; i++) if (w[i] == "main") { print w[1]; exit }
      }' "${files[@]}")
    if [ -n "$uri" ]; then printf '%s\n' "$uri"; return 0; fi
  fi
  files=()
  for f in "$dir"/sources.list.d/*.sources; do if [ -f "$f" ]; then files+=("$f"); fi; done
  [ "${#files[@]}" -gt 0 ] || return 1
  # deb822: stanzas separated by blank lines, fields Types/URIs/Suites/Components/Enabled
  uri=$(awk -v suite="$suite" '
    function has(list, word,   n, w, i) { n = split(list, w, /[ \t]+/); for (i = 1; i <= n; i++) if (w[i] == word) return 1; return 0 }
    function flush(   n, u, i) {
      if (has(types, "deb") && has(suites, suite) && has(comps, "main") && tolower(enabled) != "no") {
        n = split(uris, u, /[ \t]+/)
        for (i = 1; i <= n; i++) if (u[i] != "" && u[i] !~ /^cdrom:/) { print u[i]; found = 1; exit }
      }
      types = uris = suites = comps = ""; enabled = "yes"
    }
    BEGIN { enabled = "yes" }
    FNR == 1 && NR > 1 { flush() }
    /^[ \t]*#/ { next }
    /^[ \t]*$/ { flush(); next }
    {
      key = tolower($0); sub(/:.*/, "", key); gsub(/[ \t]/, "", key)
      val = $0; sub(/^[^:]*:[ \t]*/, "", val)
      if (key == "types") types = val
      else if (key == "uris") uris = val
      else if (key == "suites") suites = val
      else if (key == "components") comps = val
      else if (key == "enabled") enabled = val
    }
    END { if (!found) flush() }' "${files[@]}")
  [ -n "$uri" ] || return 1
  printf '%s\n' "$uri"
}

has_backports() {
  local dir="${1:-/etc/apt}" suite="${2:-bookworm}"
  ls "$dir"/sources.list.d/*"${suite}-backports"* >/dev/null 2>&1 \
    || grep -rqs -- "${suite}-backports" "$dir/sources.list" "$dir/sources.list.d/"
}
