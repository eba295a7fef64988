#!/usr/bin/env bash
# Make a test certificate authority and the certificates of a TLS Zenoh deployment (docs/DEPLOYMENT.md).
#
#   deploy/make_certs.sh OUT_DIR [ROUTER_SAN] [CLIENT_CN...]
#
#   OUT_DIR     where to write ca.pem/ca.key, router.pem/router.key and <client>.pem/<client>.key;
#               an existing OUT_DIR/ca.pem and ca.key are reused (to add clients to a deployment)
#   ROUTER_SAN  subjectAltName of the router's certificate (default DNS:localhost,IP:127.0.0.1):
#               every name or address that clients put in their tls/HOST:PORT endpoint
#   CLIENT_CN   common names of client certificates to make (default: client); the router's
#               access control matches these names (cert_common_names)
#
# Keys are ECDSA P-256 in PKCS#8, certificates X.509 v3, valid for DAYS (default 365) days.
# For a real deployment keep ca.key offline and give each machine only its own key.
set -euo pipefail

if [[ $# -lt 1 || "$1" == -h || "$1" == --help ]]; then
    sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
fi
command -v openssl >/dev/null || { echo "make_certs.sh: openssl not found" >&2; exit 1; }

out="$1"
san="${2:-DNS:localhost,IP:127.0.0.1}"
shift $(( $# >= 2 ? 2 : 1 ))
clients=("$@")
[[ ${#clients[@]} -eq 0 ]] && clients=(client)
days="${DAYS:-365}"
mkdir -p "$out"
cd "$out"
umask 077

newkey() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

if [[ ! -f ca.pem || ! -f ca.key ]]; then
    newkey ca.key
    openssl req -x509 -new -key ca.key -sha256 -days "$days" -subj "/O=shared-attention/CN=sa-test-ca" \
        -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
        -out ca.pem
fi

# sign NAME CN EXTENSIONS: NAME.key and NAME.pem signed by the CA
sign() {
    local name="$1" cn="$2" ext="$3"
    newkey "$name.key"
    openssl req -new -key "$name.key" -subj "/O=shared-attention/CN=$cn" -out "$name.csr"
    printf '%b' "$ext" > "$name.ext"
    openssl x509 -req -in "$name.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -sha256 -days "$days" \
        -extfile "$name.ext" -out "$name.pem" 2>/dev/null
    rm -f "$name.csr" "$name.ext"
}

sign router sa-router "basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\nsubjectAltName=$san\n"
for c in "${clients[@]}"; do
    [[ "$c" =~ ^[A-Za-z0-9._-]+$ ]] || { echo "make_certs.sh: bad client name '$c'" >&2; exit 2; }
    sign "$c" "$c" "basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=clientAuth\nsubjectAltName=DNS:$c\n"
done
chmod 644 ca.pem router.pem "${clients[@]/%/.pem}"
echo "certificates in $(pwd): ca.pem router.pem/.key ${clients[*]/%/.pem/.key}"
