//! A gRPC client of `granflow serve`: submits a spec, prints the live stream, then
//! the summary.
//!
//! cargo run --release --example grpc-watch -- examples/fig3-layered.json [http://127.0.0.1:50051]
//! (with GRANFLOW_TOKEN set, it sends the token)

use granflow::service::grpc::proto::{self, job_event::Payload, simulations_client::SimulationsClient};
use tokio_stream::StreamExt;

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let spec = std::fs::read_to_string(args.next().ok_or("usage: grpc-watch SPEC.json [ADDRESS]")?)?;
    let address = args.next().unwrap_or_else(|| "http://127.0.0.1:50051".into());
    let token = std::env::var("GRANFLOW_TOKEN").ok();
    let channel = tonic::transport::Channel::from_shared(address)?.connect().await?;
    let mut client = SimulationsClient::with_interceptor(channel, move |mut request: tonic::Request<()>| {
        if let Some(token) = &token {
            let value = format!("Bearer {token}").parse().map_err(|_| tonic::Status::invalid_argument("token"))?;
            request.metadata_mut().insert("authorization", value);
        }
        Ok(request)
    });

    let job = client.submit_job(proto::SubmitJobRequest { spec_json: spec, ..Default::default() }).await?.into_inner();
    println!("submitted {}", job.id);
    let watch = proto::WatchJobRequest { id: job.id.clone(), after_seq: 0 };
    let mut events = client.watch_job(watch).await?.into_inner();
    while let Some(event) = events.next().await {
        match event?.payload {
            Some(Payload::Progress(p)) => {
                println!(
                    "t* {:>8.3}  {:>5.1} %  {:.2e} events/s",
                    p.t_star.unwrap_or(p.t),
                    100.0 * p.fraction,
                    p.events_per_second
                )
            }
            Some(Payload::Stress(s)) => {
                if let (Some(t), Some(top), Some(bottom)) =
                    (s.t_star.last(), s.p_star_top.last(), s.p_star_bottom.last())
                {
                    println!("t* {t:>8.3}  P*top {top:.3}  P*bottom {bottom:.3}  ({} samples)", s.t_star.len());
                }
            }
            Some(Payload::Q6(q)) => println!("t* {:>8.3}  Q6 {:?} over {} bonds", q.t_star, q.q6, q.bonds),
            Some(Payload::Profile(p)) => {
                let mean = p.solid_fraction.iter().sum::<f64>() / p.solid_fraction.len().max(1) as f64;
                println!("t* {:>8.3}  {} layers, mean φ {mean:.3}", p.t_star, p.z_star.len());
            }
            Some(Payload::Positions(p)) => {
                println!("t* {:>8.3}  {} centres (every {})", p.t_star, p.z_star.len(), p.every)
            }
            Some(Payload::Status(s)) => println!("status {:?} {:?}", s.status(), s.error),
            Some(Payload::Done(_)) | None => break,
        }
    }
    let mut summary = Vec::new();
    let mut chunks = client.get_result(proto::GetResultRequest { id: job.id, file: String::new() }).await?.into_inner();
    while let Some(chunk) = chunks.next().await {
        summary.extend(chunk?.data);
    }
    println!("{}", String::from_utf8_lossy(&summary));
    Ok(())
}
