#!/usr/bin/env bash
# Issue 17, outputs: all outputs of a command are renamed only when the whole
# command succeeded; --no-clobber cannot be raced; SIGTERM/INT/HUP leave no
# temporary; temporaries of dead writers are removed by the next run there.
source "$(dirname "$0")/lib.bash"

oiiotool --pattern constant:color=0.2,0.4,0.6 32x16 3 -d float -o a.exr
oiiotool --pattern constant:color=0.1,0.1,0.1 32x16 3 -d float -o b.exr
oiiotool --pattern constant:color=0.5 32x16 1 -d float -o m.exr
oiiotool --pattern constant:color=0.1,0.1,0.1 16x16 3 -d float -o small.exr
no_temporaries() {  # no_temporaries LABEL
  if ls -a | grep -q dfxtmp; then fail "$1: temporary left: $(ls -a | grep dfxtmp)"; else pass; fi
}

# A command failing at its second -o leaves the first target as it was.
cp a.exr first.exr; before="$(md5sum < first.exr)"
run_dfx b.exr -o first.exr -o no/such/folder/second.exr
expect_rc 1 "second -o fails"; expect_out "no/such/folder" "second -o message"
[ "$(md5sum < first.exr)" = "$before" ] && pass || fail "the first -o was replaced by a failing command"
no_temporaries "second -o fails"
# ... and one failing in an operator after an -o, too (a new name stays absent).
run_dfx b.exr -o new_first.exr a.exr small.exr b.exr m.exr --diffcomp -o second.exr
expect_rc 1 "operator fails after -o"; expect_no_file new_first.exr "operator fails after -o"
[ ! -e second.exr ] && pass || fail "second.exr written"
# Success renames all of them; a later -o to the same name wins; a file the
# command wrote is read back from what it wrote.
run_dfx b.exr -o one.exr -o two.exr a.exr -o two.exr two.exr -o three.exr
expect_rc 0 "two outputs"
cmp -s <(oiiotool --dumpdata one.exr | tail -n +2) <(oiiotool --dumpdata b.exr | tail -n +2) && pass || fail "one.exr is not b"
cmp -s <(oiiotool --dumpdata two.exr | tail -n +2) <(oiiotool --dumpdata a.exr | tail -n +2) && pass || fail "two.exr is not a (the later -o)"
cmp -s <(oiiotool --dumpdata three.exr | tail -n +2) <(oiiotool --dumpdata a.exr | tail -n +2) && pass || fail "three.exr was not read from the staged two.exr"
no_temporaries "two outputs"

# --no-clobber: an existing target is kept (a warning); racing writers to a new
# name: exactly one writes it, every other warns, none fails.
cp a.exr keep.exr; before="$(md5sum < keep.exr)"
run_dfx --no-clobber b.exr -o keep.exr
expect_rc 0 "no-clobber"; expect_out "keep.exr already exists, not overwriting." "no-clobber warning"
[ "$(md5sum < keep.exr)" = "$before" ] && pass || fail "no-clobber overwrote keep.exr"
for round in 1 2 3 4 5; do
  rm -f race.exr
  for k in 1 2 3 4 5 6; do
    ( "$DFXTOOL" --no-clobber a.exr -o race.exr > "race_$k.log" 2>&1; echo $? > "race_$k.rc" ) &
  done
  wait
  warned=$(grep -l "race.exr already exists, not overwriting." race_*.log | wc -l)
  failed=$(cat race_*.rc | grep -vc '^0$')
  [ "$failed" -eq 0 ] && pass || fail "race round $round: $failed writers failed: $(cat race_*.log)"
  [ "$warned" -eq 5 ] && pass || fail "race round $round: $warned of 6 writers warned, wanted 5 (one wins)"
done
no_temporaries "no-clobber race"

# Signals: a temporary staged by the first -o is removed on SIGTERM, SIGINT,
# SIGHUP while the command is still working; old targets survive.
oiiotool --pattern noise:type=uniform 1024x1024 3 -d float -o big.exr
for sig in TERM INT HUP; do
  cp a.exr target.exr; before="$(md5sum < target.exr)"
  # Job control on: a script's background job would otherwise start with
  # SIGINT ignored (and dfxtool keeps an ignored signal ignored, as nohup wants).
  set -m
  "$DFXTOOL" b.exr -o target.exr big.exr -o big1.exr -o big2.exr -o big3.exr -o big4.exr > sig.log 2>&1 &
  pid=$!
  set +m
  for _ in $(seq 1 500); do ls -a | grep -q '^\.target\.dfxtmp-' && break; sleep 0.01; done
  if ls -a | grep -q '^\.target\.dfxtmp-'; then
    kill -s "$sig" "$pid"; wait "$pid"; rc=$?
    [ "$rc" -ne 0 ] && pass || fail "SIG$sig: exit 0"
    no_temporaries "SIG$sig"
    [ "$(md5sum < target.exr)" = "$before" ] && pass || fail "SIG$sig: target.exr replaced"
    [ ! -e big1.exr ] && pass || fail "SIG$sig: big1.exr written"
  else
    wait "$pid"; fail "SIG$sig: no temporary seen (the command was too quick to interrupt)"
  fi
done

# Stale temporaries: one of a dead writer (no such pid) and one whose pid is
# alive but started at another time are removed; one of a live writer is kept.
live_start="$(sed 's/.*) //' /proc/$$/stat | cut -d' ' -f20)"
touch ".x.dfxtmp-999999999-1.exr" ".y.dfxtmp-$$-$((live_start + 1)).exr" ".z.dfxtmp-$$-$live_start.exr"
run_dfx a.exr -o fresh.exr
expect_rc 0 "stale cleanup run"
[ ! -e ".x.dfxtmp-999999999-1.exr" ] && pass || fail "dead writer's temporary kept"
[ ! -e ".y.dfxtmp-$$-$((live_start + 1)).exr" ] && pass || fail "reused pid's temporary kept"
[ -e ".z.dfxtmp-$$-$live_start.exr" ] && pass || fail "live writer's temporary removed"
rm -f ".z.dfxtmp-$$-$live_start.exr"
finish
