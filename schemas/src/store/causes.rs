//! What an object store's error says, with the causes its own message leaves out.
//!
//! object_store's S3 errors end at the HTTP client's summary ("HTTP error: error sending
//! request"); why the request failed (a refused connection, a certificate the platform does not
//! trust) is only in the error's `source` chain. The output location's errors print that chain
//! too, and say what to do where the cause is a certificate.

use std::error::Error;

/// `error`'s message, then each cause in its `source` chain that the text so far does not
/// already say, joined by ": ".
pub(crate) fn with_causes(error: &object_store::Error) -> String {
    let mut text = error.to_string();
    let mut certificate = false;
    let mut cause = error.source();
    while let Some(current) = cause {
        let message = current.to_string();
        certificate |= message.contains("certificate");
        if !message.is_empty() && !text.contains(&message) {
            text.push_str(": ");
            text.push_str(&message);
        }
        cause = current.source();
    }
    if certificate {
        text.push_str(
            " (the server's TLS certificate was not accepted: if a private authority signed it, name that \
             authority's PEM file in SSL_CERT_FILE)",
        );
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct Layer(&'static str, Option<Box<Layer>>);

    impl std::fmt::Display for Layer {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str(self.0)
        }
    }

    impl Error for Layer {
        fn source(&self) -> Option<&(dyn Error + 'static)> {
            self.1.as_deref().map(|layer| layer as &(dyn Error + 'static))
        }
    }

    fn generic(layer: Layer) -> object_store::Error {
        object_store::Error::Generic { store: "S3", source: Box::new(layer) }
    }

    #[test]
    fn the_causes_a_message_leaves_out_are_added_once() {
        let refused = generic(Layer("error sending request", Some(Box::new(Layer("Connection refused", None)))));
        assert_eq!(with_causes(&refused), "Generic S3 error: error sending request: Connection refused");

        let untrusted = generic(Layer(
            "error sending request",
            Some(Box::new(Layer("invalid peer certificate: UnknownIssuer", None))),
        ));
        let text = with_causes(&untrusted);
        assert!(text.starts_with("Generic S3 error: error sending request: invalid peer certificate: UnknownIssuer ("));
        assert!(text.ends_with("in SSL_CERT_FILE)"), "{text}");

        let said = generic(Layer("timed out", None));
        assert_eq!(with_causes(&said), "Generic S3 error: timed out");
    }
}
