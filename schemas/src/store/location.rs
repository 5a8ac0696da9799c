//! Output locations and the object store behind each.

use std::path::PathBuf;
use std::sync::Arc;

use object_store::ObjectStore;
use object_store::aws::AmazonS3Builder;
use object_store::local::LocalFileSystem;
use object_store::path::Path as ObjectPath;

#[derive(Debug, thiserror::Error)]
pub enum LocationError {
    #[error("output location `{0}`: an s3 location needs a bucket, as in s3://bucket/prefix")]
    MissingBucket(String),
    // The underlying errors are named `error`, not `source`: the message already says them,
    // and a `source` would print twice in an error chain.
    #[error("output location `{location}`: cannot create the folder: {error}")]
    CreateDir { location: String, error: std::io::Error },
    #[error("output location `{location}`: {}", super::causes::with_causes(.error))]
    Store { location: String, error: object_store::Error },
    #[error("output location `{0}`: unsupported scheme; use a path, file:///path or s3://bucket/prefix")]
    Scheme(String),
    #[error(
        "output location `{location}`: {endpoint_variable} = {endpoint} names an S3-compatible server, but {missing} \
         not set; set AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY to that server's keys (with an explicit \
         endpoint, credentials never come from the cloud's instance-metadata service)"
    )]
    MissingCredentials { location: String, endpoint_variable: &'static str, endpoint: String, missing: String },
}

/// A parsed output location.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// A folder on the local file system (a plain path or `file://` URL).
    Local(PathBuf),
    /// A prefix in an S3-compatible bucket.
    S3 { bucket: String, prefix: String },
}

impl Location {
    pub fn parse(text: &str) -> Result<Self, LocationError> {
        if let Some(rest) = text.strip_prefix("s3://") {
            let (bucket, prefix) = rest.split_once('/').unwrap_or((rest, ""));
            if bucket.is_empty() {
                return Err(LocationError::MissingBucket(text.to_string()));
            }
            return Ok(Location::S3 { bucket: bucket.to_string(), prefix: prefix.trim_matches('/').to_string() });
        }
        if let Some(path) = text.strip_prefix("file://") {
            return Ok(Location::Local(PathBuf::from(path)));
        }
        if text.contains("://") {
            return Err(LocationError::Scheme(text.to_string()));
        }
        Ok(Location::Local(PathBuf::from(text)))
    }

    /// Opens the store, creating a local folder if needed, and returns it with the prefix every
    /// key of this output goes under.
    pub fn open(&self) -> Result<(Arc<dyn ObjectStore>, ObjectPath), LocationError> {
        match self {
            Location::Local(dir) => {
                std::fs::create_dir_all(dir)
                    .map_err(|error| LocationError::CreateDir { location: dir.display().to_string(), error })?;
                let store = LocalFileSystem::new_with_prefix(dir)
                    .map_err(|error| LocationError::Store { location: dir.display().to_string(), error })?;
                Ok((Arc::new(store), ObjectPath::default()))
            }
            Location::S3 { bucket, prefix } => {
                // from_env reads AWS_ACCESS_KEY_ID, AWS_SECRET_ACCESS_KEY, AWS_REGION,
                // AWS_ENDPOINT (for S3-compatible servers) and AWS_ALLOW_HTTP.
                let mut builder = AmazonS3Builder::from_env().with_bucket_name(bucket);
                if let Some((endpoint_variable, endpoint)) = explicit_endpoint() {
                    // Without keys the client would ask the instance-metadata address for them
                    // and report a confusing error about it (or hang where it is filtered).
                    if let Some(missing) = missing_keys() {
                        return Err(LocationError::MissingCredentials {
                            location: self.to_string(),
                            endpoint_variable,
                            endpoint,
                            missing,
                        });
                    }
                    builder = builder.with_allow_http(endpoint.starts_with("http://")).with_endpoint(endpoint);
                }
                let store =
                    builder.build().map_err(|error| LocationError::Store { location: self.to_string(), error })?;
                Ok((Arc::new(store), ObjectPath::from(prefix.as_str())))
            }
        }
    }
}

/// The S3-compatible endpoint the environment names, with the variable that named it.
fn explicit_endpoint() -> Option<(&'static str, String)> {
    ["AWS_ENDPOINT_URL", "AWS_ENDPOINT"]
        .into_iter()
        .find_map(|name| std::env::var(name).ok().filter(|v| !v.is_empty()).map(|v| (name, v)))
}

/// Which of the static keys are unset (`AWS_SECRET_ACCESS_KEY is`, `AWS_ACCESS_KEY_ID and
/// AWS_SECRET_ACCESS_KEY are`), or none when both are there.
fn missing_keys() -> Option<String> {
    let unset: Vec<&str> = ["AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY"]
        .into_iter()
        .filter(|name| std::env::var(name).map_or(true, |v| v.is_empty()))
        .collect();
    match unset.as_slice() {
        [] => None,
        [one] => Some(format!("{one} is")),
        _ => Some(format!("{} are", unset.join(" and "))),
    }
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Location::Local(path) => write!(f, "{}", path.display()),
            Location::S3 { bucket, prefix } if prefix.is_empty() => write!(f, "s3://{bucket}"),
            Location::S3 { bucket, prefix } => write!(f, "s3://{bucket}/{prefix}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_form() {
        assert_eq!(Location::parse("out/run1").unwrap(), Location::Local("out/run1".into()));
        assert_eq!(Location::parse("file:///tmp/x").unwrap(), Location::Local("/tmp/x".into()));
        assert_eq!(
            Location::parse("s3://bucket/runs/a/").unwrap(),
            Location::S3 { bucket: "bucket".into(), prefix: "runs/a".into() }
        );
        assert_eq!(
            Location::parse("s3://bucket").unwrap(),
            Location::S3 { bucket: "bucket".into(), prefix: String::new() }
        );
        assert!(matches!(Location::parse("s3:///x"), Err(LocationError::MissingBucket(_))));
        assert!(matches!(Location::parse("gs://b/x"), Err(LocationError::Scheme(_))));
    }

    #[test]
    fn s3_backend_is_selectable() {
        // Building the client needs no server; requests would go to the configured endpoint.
        let location = Location::parse("s3://some-bucket/prefix").unwrap();
        // SAFETY: tests in this module do not read these variables concurrently.
        unsafe {
            std::env::set_var("AWS_ACCESS_KEY_ID", "test");
            std::env::set_var("AWS_SECRET_ACCESS_KEY", "test");
            std::env::set_var("AWS_REGION", "us-east-1");
        }
        let (store, prefix) = location.open().unwrap();
        assert_eq!(prefix.as_ref(), "prefix");
        assert!(store.to_string().contains("some-bucket"));
    }
}
