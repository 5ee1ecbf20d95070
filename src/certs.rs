//! `weldcell certs DIR`: a demo certificate authority and one certificate per role of a cell,
//! for Zenoh TLS with mutual authentication ([`weldcell_transport::zen::Tls`]).
//!
//! Files: `ca.pem` (the CA's certificate; its key is not kept, so no further certificate can be
//! signed with it), and `<role>.pem` + `<role>.key` for the roles `coordinator`,
//! `agent-<robot id>` for every robot, `monitor`, and `operator` (a monitor that may also send
//! `weldcell pause | resume | stop`). Each certificate's common name is its role,
//! which is what the coordinator's access control matches; the coordinator's also names the
//! hosts it is reached at. ECDSA P-256 keys, PKCS#8 PEM, mode 0600. The directory is written
//! under a temporary name and renamed when complete: a failure leaves nothing half-written.

use std::path::{Path, PathBuf};

use anyhow::Context;
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};

/// Makes the CA and the role certificates in `dir` (which must not exist) for `robots`, the
/// coordinator's certificate valid for `hosts`; returns the files written.
pub fn make(dir: &Path, robots: &[String], hosts: &[String]) -> anyhow::Result<Vec<PathBuf>> {
    if dir.exists() {
        anyhow::bail!("{}: already exists; certs writes a new directory only", dir.display());
    }
    if hosts.is_empty() {
        anyhow::bail!("--host: the coordinator's certificate needs at least one host name");
    }
    for r in robots {
        if r.is_empty() || !r.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            anyhow::bail!("robot id '{r}': a certificate name takes [A-Za-z0-9_-] only");
        }
    }
    let name = dir.file_name().context("certs DIR needs a final path component")?;
    let parent = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let tmp = parent.join(format!(".{}.partial-{}", name.to_string_lossy(), std::process::id()));
    let result = write_all(&tmp, robots, hosts);
    match result {
        Ok(names) => {
            std::fs::rename(&tmp, dir)
                .with_context(|| format!("renaming {} to {}", tmp.display(), dir.display()))?;
            Ok(names.into_iter().map(|n| dir.join(n)).collect())
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            Err(e)
        }
    }
}

fn write_all(tmp: &Path, robots: &[String], hosts: &[String]) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let mut ca_params = CertificateParams::new(Vec::<String>::new())?;
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca_params.distinguished_name.push(DnType::CommonName, "weldcell demo CA");
    ca_params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let ca_key = KeyPair::generate()?;
    let ca = ca_params.self_signed(&ca_key)?;
    let issuer = Issuer::from_params(&ca_params, &ca_key);
    let mut names = vec!["ca.pem".to_string()];
    write(tmp, "ca.pem", ca.pem().as_bytes(), false)?;
    let mut roles: Vec<(String, Vec<String>)> = vec![("coordinator".into(), hosts.to_vec())];
    roles.extend(robots.iter().map(|r| (weldcell_transport::zen::agent_role(r), vec![])));
    roles.push(("monitor".into(), vec![]));
    roles.push(("operator".into(), vec![]));
    for (role, sans) in roles {
        let mut p = CertificateParams::new(sans)?;
        p.distinguished_name.push(DnType::CommonName, role.as_str());
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages =
            vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth];
        let key = KeyPair::generate()?;
        let cert = p.signed_by(&key, &issuer)?;
        write(tmp, &format!("{role}.pem"), cert.pem().as_bytes(), false)?;
        write(tmp, &format!("{role}.key"), key.serialize_pem().as_bytes(), true)?;
        names.push(format!("{role}.pem"));
        names.push(format!("{role}.key"));
    }
    Ok(names)
}

fn write(dir: &Path, name: &str, bytes: &[u8], secret: bool) -> anyhow::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let p = dir.join(name);
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(if secret { 0o600 } else { 0o644 })
        .open(&p)
        .with_context(|| format!("creating {}", p.display()))?;
    f.write_all(bytes).with_context(|| format!("writing {}", p.display()))?;
    f.sync_all()?;
    Ok(())
}
