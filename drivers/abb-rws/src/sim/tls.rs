//! The simulated RWS 2.0 server's HTTPS: a self-signed certificate made at start (as a
//! controller's is), for 127.0.0.1 and localhost.

use std::sync::Arc;
use tokio_rustls::TlsAcceptor;
use tokio_rustls::rustls::ServerConfig;
use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer, PrivatePkcs8KeyDer};

/// A TLS acceptor and the PEM of its certificate (for clients to pin).
pub(super) fn self_signed() -> std::io::Result<(TlsAcceptor, String)> {
    let cert = rcgen::generate_simple_self_signed(vec!["127.0.0.1".into(), "localhost".into()])
        .map_err(std::io::Error::other)?;
    let pem = cert.cert.pem();
    let der = CertificateDer::from(cert.cert.der().to_vec());
    let key = PrivateKeyDer::Pkcs8(PrivatePkcs8KeyDer::from(cert.key_pair.serialize_der()));
    // ring, as reqwest's client side uses: it builds without a C toolchain for aws-lc, and a
    // loopback simulator has no need of the post-quantum key exchange whose absence rustls
    // 0.23.48 flags by deprecating this provider.
    #[allow(deprecated)]
    let provider = tokio_rustls::rustls::crypto::ring::default_provider();
    let config = ServerConfig::builder_with_provider(Arc::new(provider))
        .with_safe_default_protocol_versions()
        .map_err(std::io::Error::other)?
        .with_no_client_auth()
        .with_single_cert(vec![der], key)
        .map_err(std::io::Error::other)?;
    Ok((TlsAcceptor::from(Arc::new(config)), pem))
}
