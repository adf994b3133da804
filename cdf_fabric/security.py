"""A lab certificate authority, per-node certificates, and the Zenoh TLS + access-control configs.

`cdf certs` builds, in one directory:
  ca.pem / ca.key                 the lab CA (keep ca.key offline)
  <node>.pem / <node>.key         one X.509 v3 certificate per node; CN = the node name, SAN = its
                                  DNS names and IPs (Zenoh rejects v1 certificates)
  router.json5                    router: TLS listener, mutual TLS, access control
  <node>.json5                    client: TLS connect with its own certificate
Access control (router, default deny, least privilege per role: ROLE_RIGHTS): every
authenticated node may subscribe, watch liveliness and receive data; it may publish the status
and declare the liveliness token of its own device names only; publishing a stream family,
serving a queryable and asking a control queryable are rights of named roles. A node that runs
several roles on one machine gets "ROLE+ROLE". A client without a certificate signed by the CA
cannot connect at all (mutual TLS).
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from .producers import PRODUCER_PREFIX
from .roles import ROLE_RIGHTS, ROLES, RoleRights  # noqa: F401  (re-exported: the table lives in roles.py)

# Information queryables anyone may ask (not control: asking changes nothing).
OPEN_QUERIES = ("camera/*/info",)


@dataclass(frozen=True)
class NodeCert:
    name: str                  # the certificate CN
    role: str                  # one role of ROLE_RIGHTS, or several joined by "+" (one machine, several nodes)
    dns: tuple[str, ...] = ("localhost",)
    ips: tuple[str, ...] = ("127.0.0.1",)

    @property
    def roles(self) -> tuple[str, ...]:
        return tuple(self.role.split("+"))


def _key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _write_key(path: Path, key) -> None:
    path.write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                       serialization.NoEncryption()))
    path.chmod(0o600)


def make_ca(out: Path, name: str = "CDF lab CA", days: int = 3650):
    key = _key()
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    now = dt.datetime.now(dt.UTC)
    cert = (x509.CertificateBuilder().subject_name(subject).issuer_name(subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .sign(key, hashes.SHA256()))
    (out / "ca.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    _write_key(out / "ca.key", key)
    return cert, key


def make_node_cert(out: Path, node: NodeCert, ca_cert, ca_key, days: int = 825) -> None:
    key = _key()
    now = dt.datetime.now(dt.UTC)
    san = [x509.DNSName(d) for d in node.dns] + [x509.IPAddress(ipaddress.ip_address(i)) for i in node.ips]
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, node.name)]))
            .issuer_name(ca_cert.subject).public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5)).not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.SubjectAlternativeName(san), critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA256()))
    (out / f"{node.name}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    _write_key(out / f"{node.name}.key", key)


def _ns(namespace: str, expr: str) -> str:
    return f"{namespace.strip('/')}/{expr}" if namespace else expr


def _producer_token(expr: str) -> str:
    """Key expression of the producer tokens `producer/<key>/<pid>` of the keys `expr` matches (canonical)."""
    return f"{PRODUCER_PREFIX}/{expr}" if expr.endswith("**") else f"{PRODUCER_PREFIX}/{expr}/*"


def _rules_of(role: str, rights: RoleRights, namespace: str) -> list[dict]:
    def keys(exprs) -> list[str]:
        return [_ns(namespace, e) for e in exprs]

    status = [f"{d}/*/status" for d in rights.devices]
    rules = [
        {"id": f"{role}-own-status", "permission": "allow", "flows": ["ingress"], "messages": ["put", "delete"],
         "key_exprs": keys(status)},
        # its node tokens, and the producer tokens of what it may publish (single-producer binding)
        {"id": f"{role}-own-token", "permission": "allow", "flows": ["ingress"], "messages": ["liveliness_token"],
         "key_exprs": keys([f"live/{d}/*" for d in rights.devices]
                           + [_producer_token(e) for e in (*status, *rights.publish)])},
    ]
    if rights.publish:
        rules.append({"id": f"{role}-publish", "permission": "allow", "flows": ["ingress"],
                      "messages": ["put", "delete"], "key_exprs": keys(rights.publish)})
    if rights.serve:
        rules.append({"id": f"{role}-serve", "permission": "allow", "flows": ["ingress"],
                      "messages": ["declare_queryable", "reply"], "key_exprs": keys(rights.serve)})
        rules.append({"id": f"{role}-receive-queries", "permission": "allow", "flows": ["egress"],
                      "messages": ["query"], "key_exprs": keys(rights.serve)})
    if rights.ask:
        rules.append({"id": f"{role}-ask", "permission": "allow", "flows": ["ingress"], "messages": ["query"],
                      "key_exprs": keys(rights.ask)})
    return rules


def access_control(nodes: list[NodeCert], namespace: str = "") -> dict:
    """The router's access-control block: default deny, least privilege per role (ROLE_RIGHTS)."""
    for node in nodes:
        unknown = [r for r in node.roles if r not in ROLE_RIGHTS]
        if unknown:
            raise ValueError(f"node {node.name}: unknown role(s) {unknown}; roles: {', '.join(ROLES)}")
    everyone = [n.name for n in nodes]
    rules = [
        # everyone may watch: subscribe, see liveliness, and receive data, replies and tokens
        {"id": "watch", "permission": "allow", "flows": ["ingress"],
         "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
         "key_exprs": ["**"]},
        {"id": "ask-info", "permission": "allow", "flows": ["ingress"], "messages": ["query"],
         "key_exprs": [_ns(namespace, e) for e in OPEN_QUERIES]},
        # egress: data, replies, and the declarations a client needs to route its own puts and queries
        {"id": "deliver", "permission": "allow", "flows": ["egress"],
         "messages": ["put", "delete", "reply", "liveliness_token", "declare_subscriber", "declare_queryable",
                      "declare_liveliness_subscriber", "liveliness_query"], "key_exprs": ["**"]},
    ]
    subjects = [{"id": "everyone", "cert_common_names": everyone}]
    policies = [{"id": "everyone", "rules": ["watch", "ask-info", "deliver"], "subjects": ["everyone"]}]
    for role, rights in ROLE_RIGHTS.items():
        names = [n.name for n in nodes if role in n.roles]
        if not names:
            continue
        role_rules = _rules_of(role, rights, namespace)
        rules += role_rules
        subjects.append({"id": f"role-{role}", "cert_common_names": names})
        policies.append({"id": f"role-{role}", "rules": [r["id"] for r in role_rules], "subjects": [f"role-{role}"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def _tls(certs: Path, node: NodeCert, side: str) -> dict:
    """The transport/link/tls block: CA, this node's key and certificate (side: listen | connect), mTLS."""
    return {"transport": {"link": {"tls": {
        "root_ca_certificate": str(certs / "ca.pem"),
        f"{side}_private_key": str(certs / f"{node.name}.key"),
        f"{side}_certificate": str(certs / f"{node.name}.pem"),
        "enable_mtls": True,
    }}}}


def router_config(certs: Path, router: NodeCert, listen: list[str], nodes: list[NodeCert], namespace: str = "") -> dict:
    return {"mode": "router", "listen": {"endpoints": listen}, "scouting": {"multicast": {"enabled": False}},
            **_tls(certs, router, "listen"), "access_control": access_control(nodes, namespace)}


def client_config(certs: Path, node: NodeCert, connect: list[str]) -> dict:
    return {"mode": "client", "connect": {"endpoints": connect}, "scouting": {"multicast": {"enabled": False}},
            **_tls(certs, node, "connect")}


def build_lab(out: str | Path, nodes: list[NodeCert], listen: list[str], connect: list[str],
              namespace: str = "") -> dict[str, Path]:
    """CA, certificates and configs for a rig; returns the config file of each node."""
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    ca_cert, ca_key = make_ca(out)
    routers = [n for n in nodes if "router" in n.roles]
    if len(routers) != 1:
        raise ValueError("exactly one node must have role router")
    files: dict[str, Path] = {}
    for node in nodes:
        make_node_cert(out, node, ca_cert, ca_key)
        cfg = router_config(out, node, listen, nodes, namespace) if "router" in node.roles \
            else client_config(out, node, connect)
        path = out / f"{node.name}.json5"
        path.write_text(json.dumps(cfg, indent=2) + "\n")
        files[node.name] = path
    return files
