#!/usr/bin/env bash
# make_keystore.sh - an SROS2 keystore made with openssl, as `ros2 security create_keystore`
# and `ros2 security create_enclave` would make it (the ros2 CLI is not in the pip wheels):
#
#   launch_scripts/make_keystore.sh KEYSTORE ENCLAVE [ENCLAVE ...]
#
# e.g. launch_scripts/make_keystore.sh /tmp/ks /gearbox_twin /monitor
#
# Creates KEYSTORE if it has no CA yet, then one enclave per name (absolute, e.g. /gearbox_twin):
#   KEYSTORE/public/ca.cert.pem            one CA for both roles (as SROS2): EC P-256, keys in
#                                          PKCS#8 (as SROS2 writes them; RustDDS reads no other)
#   KEYSTORE/public/{identity,permissions}_ca.cert.pem -> ca.cert.pem
#   KEYSTORE/private/ca.key.pem            (and the two role links)
#   KEYSTORE/enclaves/governance.{xml,p7s} SROS2's default governance: no unauthenticated
#                                          participants, join access control, discovery and
#                                          liveliness encrypted, RTPS signed, every topic with
#                                          read/write access control and encrypted data
#   KEYSTORE/enclaves/<enclave>/           cert.pem + key.pem (subject CN=<enclave>, signed by
#                                          the CA), permissions.{xml,p7s} (publish and subscribe
#                                          every topic in domains 0-232), and copies of
#                                          identity_ca.cert.pem, permissions_ca.cert.pem,
#                                          governance.p7s: the six files the node reads
# Use it with ROS_SECURITY_KEYSTORE=KEYSTORE ROS_SECURITY_ENABLE=true
# ROS_SECURITY_STRATEGY=Enforce and `--ros-args --enclave /gearbox_twin` (docs/ros_node.md,
# "DDS Security"). Private keys are unencrypted, as SROS2 writes them: keep the keystore private.
# Needs: openssl (1.1 or 3).
set -euo pipefail

if [[ $# -lt 2 || "${1:-}" == "-h" || "${1:-}" == "--help" ]]; then
    sed -n '2,26s/^# \{0,1\}//p' "${BASH_SOURCE[0]}" >&2
    exit 2
fi
command -v openssl >/dev/null || { echo "make_keystore.sh: openssl not found" >&2; exit 1; }
ks="$1"
shift
days=3650
mkdir -p "${ks}/public" "${ks}/private" "${ks}/enclaves"
umask 077

if [[ ! -f "${ks}/private/ca.key.pem" ]]; then
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "${ks}/private/ca.key.pem"
    openssl req -x509 -new -key "${ks}/private/ca.key.pem" -out "${ks}/public/ca.cert.pem" \
        -days "${days}" -sha256 -subj "/CN=gearbox_twin_keystore_ca"
    for role in identity permissions; do
        ln -sf ca.cert.pem "${ks}/public/${role}_ca.cert.pem"
        ln -sf ca.key.pem "${ks}/private/${role}_ca.key.pem"
    done
    cat > "${ks}/enclaves/governance.xml" <<'XML'
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range><min>0</min><max>232</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML
    openssl smime -sign -text -in "${ks}/enclaves/governance.xml" -out "${ks}/enclaves/governance.p7s" \
        -signer "${ks}/public/permissions_ca.cert.pem" -inkey "${ks}/private/permissions_ca.key.pem"
fi

now="$(date -u +%Y-%m-%dT%H:%M:%S)"
until="$(date -u -d "+${days} days" +%Y-%m-%dT%H:%M:%S)"
for enclave in "$@"; do
    if [[ "${enclave}" != /* || "${enclave}" == *..* ]]; then
        echo "make_keystore.sh: enclave '${enclave}' must be absolute and must not contain '..'" >&2
        exit 2
    fi
    dir="${ks}/enclaves/${enclave#/}"
    mkdir -p "${dir}"
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "${dir}/key.pem"
    # the subject is CN=<enclave>; openssl's -subj separates RDNs with '/', so the enclave's
    # slashes are escaped
    openssl req -new -key "${dir}/key.pem" -out "${dir}/req.pem" -subj "/CN=${enclave//\//\\/}"
    # (openssl x509 -req chatters on stderr when it succeeds: shown only when it fails)
    if ! out="$(openssl x509 -req -in "${dir}/req.pem" -CA "${ks}/public/identity_ca.cert.pem" \
        -CAkey "${ks}/private/identity_ca.key.pem" -set_serial "0x$(openssl rand -hex 8)" \
        -days "${days}" -sha256 -out "${dir}/cert.pem" 2>&1)"; then
        echo "${out}" >&2
        exit 1
    fi
    rm -f "${dir}/req.pem"
    cat > "${dir}/permissions.xml" <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="${enclave}">
      <subject_name>CN=${enclave}</subject_name>
      <validity>
        <not_before>${now}</not_before>
        <not_after>${until}</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range><min>0</min><max>232</max></id_range>
        </domains>
        <publish><topics><topic>*</topic></topics></publish>
        <subscribe><topics><topic>*</topic></topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
    openssl smime -sign -text -in "${dir}/permissions.xml" -out "${dir}/permissions.p7s" \
        -signer "${ks}/public/permissions_ca.cert.pem" -inkey "${ks}/private/permissions_ca.key.pem"
    cp -L "${ks}/public/identity_ca.cert.pem" "${dir}/identity_ca.cert.pem"
    cp -L "${ks}/public/permissions_ca.cert.pem" "${dir}/permissions_ca.cert.pem"
    cp "${ks}/enclaves/governance.p7s" "${dir}/governance.p7s"
    echo "${dir}"
done
