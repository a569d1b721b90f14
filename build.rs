//! Generates the gRPC messages and services from proto/ with the vendored protoc.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let protoc = protoc_bin_vendored::protoc_bin_path()?;
    // build scripts run single-threaded, before any code that reads the environment
    std::env::set_var("PROTOC", protoc);
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    tonic_prost_build::configure()
        // a request that does not decode is INVALID_ARGUMENT (src/service/codec.rs)
        .codec_path("crate::service::codec::StrictCodec")
        .file_descriptor_set_path(out.join("granflow_descriptor.bin"))
        .compile_protos(&["proto/granflow/v1/granflow.proto"], &["proto"])?;
    Ok(())
}
