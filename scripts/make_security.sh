#!/usr/bin/env bash
# Makes everything DDS Security needs for a marths test, with openssl:
#   a test identity CA and a permissions CA (EC prime256v1),
#   per service an identity certificate and key, signed by the identity CA,
#   the governance document and per service a permissions document, both
#   signed (S/MIME) by the permissions CA.
# Who may write and read what is in deploy/security/access.txt (only the
# controller writes ActuatorCommand, only numsub writes Target).
#
#   scripts/make_security.sh DIR [--services numsub,controller,...]
#                                [--days N] [--domains MIN-MAX]
#                                [--protection payload|full]
#
# DIR afterwards (what a host needs: the two CA certificates, governance.p7s
# and its services' folders; never ca-private/):
#   identity_ca.pem  permissions_ca.pem  governance.p7s  governance.xml
#   SERVICE/identity.pem  SERVICE/identity_key.pem  SERVICE/permissions.p7s  SERVICE/permissions.xml
#   ca-private/identity_ca_key.pem  ca-private/permissions_ca_key.pem
# Existing CAs in DIR are reused, so services can be added later.
# The services take it with `--security DIR` (`marths run --security DIR`).
set -euo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
templates="$here/deploy/security"
services="numsub,controller,plant,recorder,monitor,launcher"
days=365
domains="0-230"
protection="payload"

usage() {
  sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'
  exit "${1:-2}"
}
die() { echo "make_security.sh: $*" >&2; exit 1; }

dir=""
while (($#)); do
  case "$1" in
    --services) services="${2:?--services needs a list}"; shift 2 ;;
    --days) days="${2:?--days needs a number}"; shift 2 ;;
    --domains) domains="${2:?--domains needs MIN-MAX}"; shift 2 ;;
    --protection) protection="${2:?--protection needs payload or full}"; shift 2 ;;
    -h|--help) usage 0 ;;
    -*) die "unknown option '$1' (see --help)" ;;
    *) [ -z "$dir" ] || die "one DIR only (got '$dir' and '$1')"; dir="$1"; shift ;;
  esac
done
[ -n "$dir" ] || usage

command -v openssl >/dev/null 2>&1 ||
  die "openssl not found: install Debian's openssl package (apt-get install openssl, or scripts/setup.sh)"
[[ "$days" =~ ^[0-9]+$ ]] && ((days > 0)) || die "--days '$days': a positive whole number of days"
[[ "$domains" =~ ^([0-9]+)-([0-9]+)$ ]] || die "--domains '$domains': use MIN-MAX, e.g. 0-230"
dmin="${BASH_REMATCH[1]}"; dmax="${BASH_REMATCH[2]}"
((dmin <= dmax && dmax <= 232)) || die "--domains '$domains': need MIN <= MAX <= 232"
case "$protection" in
  payload) rtps=NONE; metadata=NONE ;;
  full) rtps=ENCRYPT; metadata=ENCRYPT ;;
  *) die "--protection '$protection': use payload (encrypted samples) or full (also every RTPS message)" ;;
esac
for f in access.txt governance.xml.in permissions.xml.in; do
  [ -r "$templates/$f" ] || die "template $templates/$f is missing"
done

# The access table: service -> "publish=..." and "subscribe=...".
declare -A pub sub
while read -r name p s rest; do
  [[ -z "$name" || "$name" == \#* ]] && continue
  [[ "$p" == publish=* && "$s" == subscribe=* && -z "$rest" ]] ||
    die "$templates/access.txt: line for '$name' must be: NAME publish=T1,T2 subscribe=T3,T4"
  pub[$name]="${p#publish=}"
  sub[$name]="${s#subscribe=}"
done <"$templates/access.txt"
IFS=',' read -r -a wanted <<<"$services"
((${#wanted[@]})) || die "--services is empty"
for s in "${wanted[@]}"; do
  [[ "$s" =~ ^[a-z][a-z0-9_-]*$ ]] || die "--services: '$s' is not a service name"
  [ -n "${pub[$s]+x}" ] || die "--services: '$s' has no line in $templates/access.txt (known: ${!pub[*]})"
done

mkdir -p "$dir/ca-private"
chmod 700 "$dir/ca-private"
dir="$(cd "$dir" && pwd)"
log() { echo "make_security.sh: $*"; }
# openssl is quiet unless it fails; then its own message says why.
ossl() {
  local out
  if ! out="$(openssl "$@" 2>&1)"; then
    die "openssl $1 failed: $out"
  fi
}

new_key() { ossl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:prime256v1 -out "$1"; chmod 600 "$1"; }

make_ca() { # name file key subject
  if [ -s "$2" ] && [ -s "$3" ]; then
    log "reusing $1 $2"
    return
  fi
  new_key "$3"
  ossl req -x509 -new -key "$3" -sha256 -days "$days" -subj "$4" -out "$2"
  log "made $1 $2"
}
make_ca "identity CA" "$dir/identity_ca.pem" "$dir/ca-private/identity_ca_key.pem" "/C=US/O=marths/CN=marths test identity CA"
make_ca "permissions CA" "$dir/permissions_ca.pem" "$dir/ca-private/permissions_ca_key.pem" "/C=US/O=marths/CN=marths test permissions CA"

sign() { # in out: S/MIME, clear text, signed by the permissions CA
  ossl smime -sign -text -in "$1" -out "$2" -signer "$dir/permissions_ca.pem" \
    -inkey "$dir/ca-private/permissions_ca_key.pem"
}

sed -e "s/@DOMAIN_MIN@/$dmin/g" -e "s/@DOMAIN_MAX@/$dmax/g" -e "s/@RTPS_PROTECTION@/$rtps/g" \
  -e "s/@METADATA_PROTECTION@/$metadata/g" "$templates/governance.xml.in" >"$dir/governance.xml"
sign "$dir/governance.xml" "$dir/governance.p7s"
log "governance $dir/governance.p7s (domains $dmin-$dmax, protection $protection)"

# One <publish> or <subscribe> element for a list of topics in every partition.
criteria() { # kind topics-comma-list partition
  local kind="$1" list="$2" part="$3" t
  [ -n "$list" ] || return 0
  echo "        <$kind>"
  echo "          <partitions><partition>$part</partition></partitions>"
  echo "          <topics>"
  IFS=',' read -r -a ts <<<"$list"
  for t in "${ts[@]}"; do echo "            <topic>marths_$t</topic>"; done
  echo "          </topics>"
  echo "        </$kind>"
}

# Validity of the grants: from a day ago (clock skew between hosts) for --days.
not_before="$(date -u -d '-1 day' +%Y-%m-%dT%H:%M:%S)"
not_after="$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)"
for s in "${wanted[@]}"; do
  d="$dir/$s"
  mkdir -p "$d"
  subject_dn="/C=US/O=marths/CN=$s"
  new_key "$d/identity_key.pem"
  ossl req -new -key "$d/identity_key.pem" -subj "$subject_dn" -out "$d/identity.csr"
  ossl x509 -req -in "$d/identity.csr" -CA "$dir/identity_ca.pem" -CAkey "$dir/ca-private/identity_ca_key.pem" \
    -CAcreateserial -CAserial "$dir/ca-private/identity_ca.srl" -sha256 -days "$days" -out "$d/identity.pem"
  rm -f "$d/identity.csr"
  # Cyclone 0.10.2 compares the subject with no spaces after the commas.
  rules="$(criteria publish "${pub[$s]}" '*'; criteria subscribe "${sub[$s]}" '*'
    # marths::Node creates all eight topics of a test on its participant, and
    # creating a topic needs it in some rule. This one names them in a partition
    # no test uses: the topics can be created, no data of a test can pass.
    criteria subscribe "Target,Restoring,ActuatorCommand,DaqSample,ServiceStatus,TestControl,TestState,Event" 'marths.topic-only')"
  awk -v service="$s" -v subject="CN=$s,O=marths,C=US" -v nb="$not_before" -v na="$not_after" \
    -v dmin="$dmin" -v dmax="$dmax" -v rules="$rules" '
    { gsub(/@SERVICE@/, service); gsub(/@SUBJECT@/, subject); gsub(/@NOT_BEFORE@/, nb); gsub(/@NOT_AFTER@/, na);
      gsub(/@DOMAIN_MIN@/, dmin); gsub(/@DOMAIN_MAX@/, dmax);
      if ($0 ~ /@RULES@/) print rules; else print }' "$templates/permissions.xml.in" >"$d/permissions.xml"
  sign "$d/permissions.xml" "$d/permissions.p7s"
  log "$s: $d (publishes: ${pub[$s]:-nothing}; subscribes: ${sub[$s]:-nothing})"
done
