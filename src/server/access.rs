//! Who may render (contract 7.5): API keys presented as `Authorization:
//! Bearer`, and GET URLs signed with HMAC-SHA256.
//!
//! Nothing here keeps or logs a key's text after start-up: API keys are held
//! as their SHA-256 digests, and the signing keys only inside their prepared
//! HMAC states.

use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};

use axum::http::{header, HeaderMap, Method};
use base64::engine::general_purpose::URL_SAFE_NO_PAD;
use base64::Engine as _;
use hmac::{Hmac, Mac};
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

use crate::config::{Secret, ServeConfig};

type HmacSha256 = Hmac<Sha256>;

/// The part of a query string that starts its signature.
const SIGNATURE_MARK: &str = "&sig=";

/// Why a request was not let in: the text of its 401 or 403 answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// No `Authorization` header where one is needed (401).
    #[error("this route needs an API key: send Authorization: Bearer <key>")]
    MissingKey,
    /// An `Authorization` header that is not a known bearer key (401).
    #[error("the API key is not valid (Authorization: Bearer <key>)")]
    WrongKey,
    /// A GET without a key or a signature (403).
    #[error("this URL needs a signature: its query must end in &sig=<HMAC-SHA256 of the query before it, base64url>")]
    MissingSignature,
    /// A signature that no signing key made for this query (403).
    #[error("the URL's signature is not valid for its query")]
    BadSignature,
    /// A signed `exp` that is not a whole number of unix seconds (403).
    #[error("the URL's exp must be unix seconds")]
    BadExpiry,
    /// A signed URL whose `exp` has passed (403).
    #[error("the signed URL has expired")]
    Expired,
}

impl Refusal {
    /// A refusal about the key (401 with `WWW-Authenticate`) rather than
    /// about a URL's signature (403).
    pub fn is_unauthenticated(self) -> bool {
        matches!(self, Refusal::MissingKey | Refusal::WrongKey)
    }
}

/// A start-up or reload failure of the keys.
#[derive(Debug, thiserror::Error)]
pub enum KeysError {
    /// The keys file could not be read.
    #[error("reading the API keys file {}: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// The keys the service checks, from [`ServeConfig`]: API keys (from flags,
/// the environment and `--api-keys-file`, which SIGHUP re-reads) and
/// signing keys.
#[derive(Debug)]
pub struct Access {
    /// Digests of the keys given as flags or in the environment.
    fixed: Vec<[u8; 32]>,
    /// `--api-keys-file`, if any.
    file: Option<PathBuf>,
    /// Digests of every API key in force: `fixed` and the file's.
    api_keys: RwLock<Arc<Vec<[u8; 32]>>>,
    /// The signing keys, each as an HMAC state keyed and ready to clone.
    signing: Vec<HmacSha256>,
}

impl Access {
    /// The keys of `config`, the keys file read once.
    pub fn new(config: &ServeConfig) -> Result<Access, KeysError> {
        let fixed: Vec<[u8; 32]> = config.api_keys().map(digest).collect();
        let signing = config
            .signing_keys()
            .filter_map(|key| HmacSha256::new_from_slice(key.as_bytes()).ok())
            .collect();
        let access = Access {
            fixed,
            file: config.api_keys_file.clone(),
            api_keys: RwLock::new(Arc::new(Vec::new())),
            signing,
        };
        access.reload()?;
        Ok(access)
    }

    /// Reads the keys file again (SIGHUP): the keys in force become the
    /// fixed ones and the file's. On a failure the keys stay as they were.
    /// Gives the number of keys now in force.
    pub fn reload(&self) -> Result<usize, KeysError> {
        let mut keys = self.fixed.clone();
        if let Some(path) = &self.file {
            keys.extend(read_keys_file(path)?.iter().map(|k| digest(k.expose())));
        }
        let count = keys.len();
        if let Ok(mut current) = self.api_keys.write() {
            *current = Arc::new(keys);
        }
        Ok(count)
    }

    /// Whether any key is configured: with none the service is open.
    pub fn is_open(&self) -> bool {
        self.signing.is_empty() && self.file.is_none() && self.current_keys().is_empty()
    }

    fn current_keys(&self) -> Arc<Vec<[u8; 32]>> {
        self.api_keys
            .read()
            .map(|keys| Arc::clone(&keys))
            .unwrap_or_default()
    }

    /// Lets a request to a keyed route in, or says why not. A bearer key is
    /// checked when sent; without one, a GET may carry a signature in its
    /// query (when signing keys are set). `now` is unix seconds.
    pub fn admit(
        &self,
        method: &Method,
        headers: &HeaderMap,
        query: Option<&str>,
        now: u64,
    ) -> Result<(), Refusal> {
        if self.is_open() {
            return Ok(());
        }
        if let Some(authorization) = headers.get(header::AUTHORIZATION) {
            let key = bearer_token(authorization.as_bytes()).ok_or(Refusal::WrongKey)?;
            return if self.is_api_key(key) {
                Ok(())
            } else {
                Err(Refusal::WrongKey)
            };
        }
        let is_get = method == Method::GET || method == Method::HEAD;
        if is_get && !self.signing.is_empty() {
            return self.check_signature(query.unwrap_or(""), now);
        }
        Err(Refusal::MissingKey)
    }

    /// Whether `key` is one of the API keys in force. Compared as SHA-256
    /// digests, every stored digest in constant time and none skipped, so
    /// the time taken tells neither how much of a key matched nor its length.
    fn is_api_key(&self, key: &[u8]) -> bool {
        let presented = digest(key);
        let found = self
            .current_keys()
            .iter()
            .fold(subtle::Choice::from(0), |found, known| {
                found | known.ct_eq(&presented)
            });
        bool::from(found)
    }

    /// A signed query: `...&sig=<base64url HMAC-SHA256 of the part before>`,
    /// valid for one of the signing keys (HMAC's own constant-time check),
    /// and every `exp` in the signed part not past.
    fn check_signature(&self, query: &str, now: u64) -> Result<(), Refusal> {
        // The last mark: a signature never contains one (base64url has no `&`).
        let (signed, signature) = query
            .rsplit_once(SIGNATURE_MARK)
            .ok_or(Refusal::MissingSignature)?;
        let tag = URL_SAFE_NO_PAD
            .decode(signature)
            .map_err(|_| Refusal::BadSignature)?;
        let valid = self.signing.iter().any(|key| {
            let mut mac = key.clone();
            mac.update(signed.as_bytes());
            mac.verify_slice(&tag).is_ok()
        });
        if !valid {
            return Err(Refusal::BadSignature);
        }
        for (name, value) in form_urlencoded::parse(signed.as_bytes()) {
            if name == "exp" {
                let expiry: u64 = value.parse().map_err(|_| Refusal::BadExpiry)?;
                if now > expiry {
                    return Err(Refusal::Expired);
                }
            }
        }
        Ok(())
    }
}

/// SHA-256 of a key's bytes.
fn digest(key: impl AsRef<[u8]>) -> [u8; 32] {
    Sha256::digest(key.as_ref()).into()
}

/// The token of `Bearer <token>` (the scheme in any case, RFC 9110 §11.1).
fn bearer_token(value: &[u8]) -> Option<&[u8]> {
    let scheme = value.get(..7)?;
    if !scheme.eq_ignore_ascii_case(b"bearer ") {
        return None;
    }
    let token = value[7..].trim_ascii();
    (!token.is_empty()).then_some(token)
}

/// The keys of an API keys file: one per line, surrounding blanks trimmed;
/// empty lines and lines starting with `#` are skipped.
pub fn read_keys_file(path: &Path) -> Result<Vec<Secret>, KeysError> {
    let text = std::fs::read_to_string(path).map_err(|source| KeysError::Read {
        path: path.to_owned(),
        source,
    })?;
    Ok(text
        .lines()
        .map(str::trim)
        .filter(|line| !line.is_empty() && !line.starts_with('#'))
        .map(|line| Secret::from(line.to_owned()))
        .collect())
}

/// `url` with `&sig=` appended: the base64url (no padding) HMAC-SHA256 of its
/// query under `key` (contract 7.5). The URL must have a query, since the
/// signature covers only the query.
pub fn sign_url(url: &str, key: &[u8]) -> Result<String, SignError> {
    let (_, query) = url.split_once('?').ok_or(SignError::NoQuery)?;
    if query.is_empty() {
        return Err(SignError::NoQuery);
    }
    if query.split('&').any(|part| part.starts_with("sig=")) {
        return Err(SignError::AlreadySigned);
    }
    let mut mac = HmacSha256::new_from_slice(key).map_err(|_| SignError::NoKey)?;
    mac.update(query.as_bytes());
    let tag = URL_SAFE_NO_PAD.encode(mac.finalize().into_bytes());
    Ok(format!("{url}{SIGNATURE_MARK}{tag}"))
}

/// Why a URL could not be signed.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub enum SignError {
    /// Nothing to sign.
    #[error("the URL has no query: a signature covers the query (add ?exp=... with --expires-in)")]
    NoQuery,
    /// A `sig` parameter is there already.
    #[error("the URL is signed already (it has a sig parameter)")]
    AlreadySigned,
    /// No key to sign with.
    #[error("no signing key")]
    NoKey,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn access(api: &[&str], signing: &[&str]) -> Access {
        let secrets = |keys: &[&str]| keys.iter().map(|k| Secret::from((*k).to_owned())).collect();
        let mut config = ServeConfig::defaults();
        config.api_key = secrets(api);
        config.signing_key = secrets(signing);
        Access::new(&config).expect("keys")
    }

    fn bearer(key: &str) -> HeaderMap {
        let mut headers = HeaderMap::new();
        let value = format!("Bearer {key}").parse().expect("header");
        headers.insert(header::AUTHORIZATION, value);
        headers
    }

    /// HMAC-SHA256 of RFC 4231's test case 2 ("Jefe"), computed here by the
    /// same function that signs URLs: the crate's HMAC is the standard one.
    #[test]
    fn the_signature_is_rfc_4231_hmac_sha256_in_base64url() {
        let signed = sign_url("/x?what do ya want for nothing?", b"Jefe").expect("signed");
        let tag = signed.rsplit_once("&sig=").expect("mark").1;
        let bytes = URL_SAFE_NO_PAD.decode(tag).expect("base64url");
        let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(
            hex,
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"
        );
        assert!(!tag.contains('=') && !tag.contains('+') && !tag.contains('/'));
    }

    #[test]
    fn open_without_keys_and_closed_with_them() {
        let get = Method::GET;
        assert_eq!(
            access(&[], &[]).admit(&get, &HeaderMap::new(), None, 0),
            Ok(())
        );
        let keyed = access(&["k-one", "k-two"], &[]);
        let none = HeaderMap::new();
        assert_eq!(
            keyed.admit(&Method::POST, &none, None, 0),
            Err(Refusal::MissingKey)
        );
        assert_eq!(
            keyed.admit(&Method::POST, &bearer("k-two"), None, 0),
            Ok(())
        );
        assert_eq!(
            keyed.admit(&Method::POST, &bearer("k-three"), None, 0),
            Err(Refusal::WrongKey)
        );
        // Without signing keys a signature is no way in.
        assert_eq!(
            keyed.admit(&get, &none, Some("scene=%7B%7D&sig=AAAA"), 0),
            Err(Refusal::MissingKey)
        );
        let mut basic = HeaderMap::new();
        basic.insert(header::AUTHORIZATION, "Basic az1vbmU=".parse().expect("h"));
        assert_eq!(keyed.admit(&get, &basic, None, 0), Err(Refusal::WrongKey));
        let mut lower = HeaderMap::new();
        lower.insert(header::AUTHORIZATION, "bearer k-one".parse().expect("h"));
        assert_eq!(keyed.admit(&get, &lower, None, 0), Ok(()));
    }

    #[test]
    fn signatures_cover_the_query_and_its_expiry() {
        let access = access(&[], &["new key", "old key"]);
        let none = HeaderMap::new();
        let get = Method::GET;
        let admit = |url: &str, now: u64| {
            let query = url.split_once('?').map(|(_, q)| q);
            access.admit(&get, &none, query, now)
        };
        for key in ["new key", "old key"] {
            let url = sign_url("/v1/render?scene=%7B%7D&exp=100", key.as_bytes()).expect("s");
            assert_eq!(admit(&url, 100), Ok(()), "{key}");
            assert_eq!(admit(&url, 101), Err(Refusal::Expired), "{key}");
        }
        let retired = sign_url("/v1/render?scene=%7B%7D", b"retired").expect("s");
        assert_eq!(admit(&retired, 0), Err(Refusal::BadSignature));
        let good = sign_url("/v1/render?scene=%7B%7D", b"new key").expect("s");
        assert_eq!(admit(&good, u64::MAX), Ok(()));
        // One byte changed anywhere: the query, or the signature.
        let tampered = good.replacen("%7B%7D", "%7B%7E", 1);
        assert_eq!(admit(&tampered, 0), Err(Refusal::BadSignature));
        let mut sig = good.clone().into_bytes();
        let last = sig.len() - 1;
        sig[last] = if sig[last] == b'A' { b'B' } else { b'A' };
        let sig = String::from_utf8(sig).expect("ascii");
        assert_eq!(admit(&sig, 0), Err(Refusal::BadSignature));
        assert_eq!(
            admit("/v1/render?scene=%7B%7D", 0),
            Err(Refusal::MissingSignature)
        );
        // The method matters: a POST needs a key.
        let query = good.split_once('?').map(|(_, q)| q);
        assert_eq!(
            access.admit(&Method::POST, &none, query, 0),
            Err(Refusal::MissingKey)
        );
    }

    #[test]
    fn a_signed_exp_must_be_unix_seconds() {
        let access = access(&[], &["k"]);
        let url = sign_url("/v1/render?scene=%7B%7D&exp=soon", b"k").expect("s");
        let query = url.split_once('?').map(|(_, q)| q);
        assert_eq!(
            access.admit(&Method::GET, &HeaderMap::new(), query, 0),
            Err(Refusal::BadExpiry)
        );
    }

    #[test]
    fn urls_without_a_query_or_signed_twice_are_not_signed() {
        assert_eq!(sign_url("/v1/presets/red", b"k"), Err(SignError::NoQuery));
        assert_eq!(sign_url("/v1/presets/red?", b"k"), Err(SignError::NoQuery));
        assert_eq!(
            sign_url("/v1/render?scene=1&sig=abc", b"k"),
            Err(SignError::AlreadySigned)
        );
    }

    #[test]
    fn the_keys_file_skips_blanks_and_comments() {
        let dir = std::env::temp_dir().join(format!("swatch-keys-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("keys");
        std::fs::write(&path, "# the keys\n  first  \n\nsecond\n").expect("write");
        let keys: Vec<String> = read_keys_file(&path)
            .expect("read")
            .iter()
            .map(|k| k.expose().to_owned())
            .collect();
        assert_eq!(keys, ["first", "second"]);
        std::fs::remove_dir_all(&dir).expect("clean");
    }
}
