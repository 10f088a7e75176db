//! `swarmtrack fleet certs`: a run's certificate authority, and one
//! certificate per agent and one for the world, for Zenoh's TLS transport
//! with mutual authentication.
//!
//! The files, in the directory given:
//!
//! | file | what |
//! | --- | --- |
//! | `ca.pem` | the run's authority (self-signed); every process trusts it alone |
//! | `world.pem`, `world.key` | the world (the router): common name `world`, the hosts it listens on as names |
//! | `agent-<i>.pem`, `agent-<i>.key` | agent `i`: common name `agent-<i>` (the router's access control reads it) |
//!
//! The authority's private key is not written: once the files are made,
//! nobody can sign another member into the run. Private keys are written
//! with owner-only permissions (0600 on Unix). The keys are ECDSA P-256,
//! drawn from the operating system's generator, not from the scenario's
//! seed: a certificate is not part of the run's result, and keys drawn
//! from a seed in the scenario file would be no secret. The certificates
//! are valid from a day before they are made for `DAYS_VALID` days.

use crate::FleetError;
use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose, SanType,
};
use std::path::{Path, PathBuf};

/// How long a run's certificates are valid.
pub const DAYS_VALID: i64 = 30;

/// Where a run's certificates are, as [`write_certs`] names them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CertDir(pub PathBuf);

impl CertDir {
    /// The authority's certificate.
    pub fn ca(&self) -> PathBuf {
        self.0.join("ca.pem")
    }

    /// The certificate and private key of a member: `None` the world,
    /// `Some(i)` agent `i`.
    pub fn member(&self, who: Option<usize>) -> (PathBuf, PathBuf) {
        let name = member_name(who);
        (self.0.join(format!("{name}.pem")), self.0.join(format!("{name}.key")))
    }

    /// Whether the files a member needs are there: a clear error naming
    /// the missing one otherwise.
    ///
    /// # Errors
    /// [`FleetError::Certs`] naming the first file that is not there.
    pub fn check(&self, who: Option<usize>) -> Result<(), FleetError> {
        let (cert, key) = self.member(who);
        for f in [self.ca(), cert, key] {
            if !f.is_file() {
                return Err(FleetError::Certs(format!(
                    "{} is not there (make it with `swarmtrack fleet certs`)",
                    f.display()
                )));
            }
        }
        Ok(())
    }
}

/// The common name of a member's certificate: `world` or `agent-<i>`.
pub fn member_name(who: Option<usize>) -> String {
    who.map_or_else(|| "world".to_string(), |i| format!("agent-{i}"))
}

/// Writes a run's authority and the certificates of the world and of
/// agents `0..agents` into `dir` (made if missing). `hosts` are the names
/// and addresses the world listens on, put in its certificate (a client
/// checks the one it connects to against them).
///
/// # Errors
/// [`FleetError::Certs`] when `agents` is 0, a host is empty, or a file
/// cannot be written.
pub fn write_certs(dir: &Path, agents: usize, hosts: &[String]) -> Result<CertDir, FleetError> {
    let err = |what: &str, e: &dyn std::fmt::Display| FleetError::Certs(format!("{what}: {e}"));
    if agents == 0 {
        return Err(FleetError::Certs("agents: at least one agent is needed".into()));
    }
    if hosts.is_empty() || hosts.iter().any(|h| h.trim().is_empty()) {
        return Err(FleetError::Certs("hosts: a non-empty name or address is needed for the world".into()));
    }
    std::fs::create_dir_all(dir).map_err(|e| err(&dir.display().to_string(), &e))?;
    let now = time::OffsetDateTime::now_utc();
    let validity = |p: &mut CertificateParams| {
        p.not_before = now - time::Duration::days(1);
        p.not_after = now + time::Duration::days(DAYS_VALID);
    };
    // the authority
    let ca_key = KeyPair::generate().map_err(|e| err("authority key", &e))?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(|e| err("authority", &e))?;
    ca.distinguished_name = name("swarmtrack run authority");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign, KeyUsagePurpose::DigitalSignature];
    validity(&mut ca);
    let ca_cert = ca.self_signed(&ca_key).map_err(|e| err("authority", &e))?;
    let out = CertDir(dir.to_path_buf());
    write(&out.ca(), ca_cert.pem().as_bytes(), false)?;
    let issuer = Issuer::new(ca, ca_key);
    for who in std::iter::once(None).chain((0..agents).map(Some)) {
        let cn = member_name(who);
        let key = KeyPair::generate().map_err(|e| err(&cn, &e))?;
        let sans = if who.is_none() { hosts.to_vec() } else { Vec::new() };
        let mut p = CertificateParams::new(sans).map_err(|e| err(&format!("{cn}: hosts"), &e))?;
        if who.is_none() {
            // an address in the list is an IP name, not a DNS one
            for san in &mut p.subject_alt_names {
                if let SanType::DnsName(d) = san
                    && let Ok(ip) = d.as_str().parse::<std::net::IpAddr>()
                {
                    *san = SanType::IpAddress(ip);
                }
            }
        }
        p.distinguished_name = name(&cn);
        p.is_ca = IsCa::ExplicitNoCa;
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        // the world is the router (a TLS server to the agents); an agent
        // is a client of it
        p.extended_key_usages =
            vec![if who.is_none() { ExtendedKeyUsagePurpose::ServerAuth } else { ExtendedKeyUsagePurpose::ClientAuth }];
        validity(&mut p);
        let cert = p.signed_by(&key, &issuer).map_err(|e| err(&cn, &e))?;
        let (cert_path, key_path) = out.member(who);
        write(&cert_path, cert.pem().as_bytes(), false)?;
        write(&key_path, key.serialize_pem().as_bytes(), true)?;
    }
    Ok(out)
}

fn name(cn: &str) -> DistinguishedName {
    let mut d = DistinguishedName::new();
    d.push(DnType::CommonName, cn);
    d
}

/// Writes `bytes` to `path`; a private key is created owner-only before
/// anything is written into it.
fn write(path: &Path, bytes: &[u8], private: bool) -> Result<(), FleetError> {
    use std::io::Write as _;
    let err = |e: std::io::Error| FleetError::Certs(format!("{}: {e}", path.display()));
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        options.mode(if private { 0o600 } else { 0o644 });
    }
    // a key file left from an earlier run keeps its mode: set it again
    let mut f = options.open(path).map_err(err)?;
    #[cfg(unix)]
    if private {
        use std::os::unix::fs::PermissionsExt as _;
        f.set_permissions(std::fs::Permissions::from_mode(0o600)).map_err(err)?;
    }
    #[cfg(not(unix))]
    let _ = private;
    f.write_all(bytes).map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_an_authority_and_one_certificate_per_member() {
        let dir = tempfile::tempdir().expect("scratch");
        let certs = write_certs(dir.path(), 3, &["127.0.0.1".into(), "localhost".into()]).expect("written");
        assert!(certs.ca().is_file());
        for who in [None, Some(0), Some(1), Some(2)] {
            certs.check(who).expect("the member's files");
            let (cert, key) = certs.member(who);
            let pem = std::fs::read_to_string(&cert).expect("cert");
            assert!(pem.starts_with("-----BEGIN CERTIFICATE-----"), "{pem}");
            let key_pem = std::fs::read_to_string(&key).expect("key");
            assert!(key_pem.contains("PRIVATE KEY"), "{}", key.display());
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt as _;
                let mode = std::fs::metadata(&key).expect("meta").permissions().mode() & 0o777;
                assert_eq!(mode, 0o600, "{}", key.display());
            }
        }
        assert!(certs.check(Some(3)).is_err(), "no agent 3 was made");
        assert!(!dir.path().join("ca.key").exists(), "the authority's key stays unwritten");
    }

    #[test]
    fn refuses_bad_input_naming_the_field() {
        let dir = tempfile::tempdir().expect("scratch");
        let e = write_certs(dir.path(), 0, &["localhost".into()]).unwrap_err().to_string();
        assert!(e.contains("agents"), "{e}");
        let e = write_certs(dir.path(), 2, &[]).unwrap_err().to_string();
        assert!(e.contains("hosts"), "{e}");
    }
}
