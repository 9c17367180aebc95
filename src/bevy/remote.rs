//! `RadiosityRemotePlugin`: start, watch and cancel bakes over the Bevy Remote Protocol.
//!
//! Data flow: a BRP client (an editor, a script, `curl` through Bevy's HTTP transport) sends a
//! JSON-RPC request → `bevy_remote` runs the method's system on the main world → the method
//! updates [`RadiositySettings`] from its params and triggers [`BakeLightmaps`] or [`CancelBake`],
//! or reads [`BakeStatus`] — exactly what the hotkey and `commands.trigger` do, so a remote bake
//! is the same bake, with its previews, atomic files and refusal while one runs.
//!
//! Methods:
//! - `radiosity.bake`, params optional `{"quality": "draft" | "default" | "high" | "ultra"
//!   (applied first; the others refine it), "convergence": f64, "dome_frequency": u32,
//!   "texels_per_unit": f32, "preview_every_shots": usize, "mode": "full" | "indirect",
//!   "subdivision": "uniform" | "adaptive", "max_elements": usize, "final_gather_rays": usize,
//!   "final_gather_scope": "everywhere" | "contacts" | "cache"}`:
//!   starts a bake of every `BakeLightmap` entity; `{"started": true}`, or an error while one
//!   runs or for a bad param (nothing changes then).
//! - `radiosity.status`: `{"running", "phase", "shots", "unshot_fraction", "previews",
//!   "completed", "message"}` from [`BakeStatus`].
//! - `radiosity.cancel`: cancels the running bake (the last good lightmaps stay);
//!   `{"cancelled": bool}`, false when none ran.
//!
//! Add it after (or with) `bevy_remote`'s `RemotePlugin`; it registers its methods when the app
//! finishes building. The transport is the app's: `RemoteHttpPlugin` (bevy's `bevy_remote`
//! feature) serves them on port 15702, e.g.
//! `curl -d '{"jsonrpc":"2.0","id":1,"method":"radiosity.bake"}' http://127.0.0.1:15702`.
//!
//! Limits: this crate depends on `bevy_remote` without its HTTP transport (which would change
//! the features of Bevy's task crate, rebuilding all of Bevy); the tests drive the methods through
//! BRP's own request channel, the path every transport feeds.

use bevy::prelude::*;
use bevy_remote::{BrpError, BrpResult, RemoteMethodSystemId, RemoteMethods, error_codes};
use serde_json::{Value, json};

use crate::bake::{BakeMode, GatherScope, Quality};
use crate::bevy::plugin::{BakeLightmaps, BakeStatus, CancelBake, RadiositySettings};
use crate::core::refine::SubdivisionMode;

/// Registers `radiosity.bake`, `radiosity.status` and `radiosity.cancel` with `RemotePlugin`.
pub struct RadiosityRemotePlugin;

/// The method names, for clients and tests.
pub const BAKE_METHOD: &str = "radiosity.bake";
pub const STATUS_METHOD: &str = "radiosity.status";
pub const CANCEL_METHOD: &str = "radiosity.cancel";

impl Plugin for RadiosityRemotePlugin {
    fn build(&self, _app: &mut App) {}

    // In `finish`, because `RemotePlugin::build` replaces the `RemoteMethods` resource: whatever
    // order the two plugins were added in, it exists (with Bevy's own methods) by now.
    fn finish(&self, app: &mut App) {
        let world = app.world_mut();
        let bake = world.register_system(bake_method);
        let status = world.register_system(status_method);
        let cancel = world.register_system(cancel_method);
        let Some(mut methods) = world.get_resource_mut::<RemoteMethods>() else {
            warn!(
                "radiosity: RadiosityRemotePlugin needs bevy_remote's RemotePlugin; no methods added"
            );
            return;
        };
        methods.insert(BAKE_METHOD, RemoteMethodSystemId::Instant(bake));
        methods.insert(STATUS_METHOD, RemoteMethodSystemId::Instant(status));
        methods.insert(CANCEL_METHOD, RemoteMethodSystemId::Instant(cancel));
    }
}

fn invalid(message: impl Into<String>) -> BrpError {
    BrpError {
        code: error_codes::INVALID_PARAMS,
        message: message.into(),
        data: None,
    }
}

/// The settings with `params` applied, or the first bad param.
fn apply_params(
    settings: &RadiositySettings,
    params: Option<&Value>,
) -> Result<RadiositySettings, BrpError> {
    let mut out = settings.clone();
    let Some(params) = params else {
        return Ok(out);
    };
    let Some(map) = params.as_object() else {
        return Err(invalid("params must be an object"));
    };
    // A preset first: the other params refine it, whatever order they came in.
    if let Some(value) = map.get("quality") {
        let quality: Quality = serde_json::from_value(value.clone()).map_err(|_| {
            invalid("quality must be \"draft\", \"default\", \"high\" or \"ultra\"")
        })?;
        out = RadiositySettings {
            output_dir: out.output_dir,
            write_exr: out.write_exr,
            lightmap_pages: out.lightmap_pages,
            layers: out.layers,
            hotkey: out.hotkey,
            preview_every_shots: out.preview_every_shots,
            ..RadiositySettings::from_quality(quality)
        };
    }
    for (key, value) in map {
        match key.as_str() {
            "quality" => {}
            "convergence" => {
                out.convergence = value
                    .as_f64()
                    .filter(|c| c.is_finite())
                    .ok_or_else(|| invalid("convergence must be a finite number"))?
            }
            "dome_frequency" => {
                out.dome_frequency = value
                    .as_u64()
                    .filter(|f| (1..=256).contains(f))
                    .ok_or_else(|| invalid("dome_frequency must be an integer in 1..=256"))?
                    as u32
            }
            "texels_per_unit" => {
                out.texels_per_unit = Some(
                    value
                        .as_f64()
                        .filter(|t| t.is_finite() && *t > 0.0)
                        .ok_or_else(|| invalid("texels_per_unit must be a positive number"))?
                        as f32,
                )
            }
            "preview_every_shots" => {
                out.preview_every_shots = value
                    .as_u64()
                    .ok_or_else(|| invalid("preview_every_shots must be a non-negative integer"))?
                    as usize
            }
            "mode" => {
                out.mode = serde_json::from_value::<BakeMode>(value.clone())
                    .map_err(|_| invalid("mode must be \"full\" or \"indirect\""))?
            }
            "subdivision" => {
                out.subdivision = serde_json::from_value::<SubdivisionMode>(value.clone())
                    .map_err(|_| invalid("subdivision must be \"uniform\" or \"adaptive\""))?
            }
            "max_elements" => {
                out.max_elements = value
                    .as_u64()
                    .filter(|n| *n > 0)
                    .ok_or_else(|| invalid("max_elements must be a positive integer"))?
                    as usize
            }
            "final_gather_rays" => {
                out.final_gather_rays = value
                    .as_u64()
                    .ok_or_else(|| invalid("final_gather_rays must be a non-negative integer"))?
                    as usize
            }
            "final_gather_scope" => {
                out.final_gather_scope = serde_json::from_value::<GatherScope>(value.clone())
                    .map_err(|_| {
                        invalid(
                            "final_gather_scope must be \"everywhere\", \"contacts\" or \"cache\"",
                        )
                    })?
            }
            other => return Err(invalid(format!("unknown param `{other}`"))),
        }
    }
    Ok(out)
}

fn bake_method(
    In(params): In<Option<Value>>,
    mut commands: Commands,
    status: Res<BakeStatus>,
    mut settings: ResMut<RadiositySettings>,
) -> BrpResult {
    if status.running {
        return Err(BrpError {
            code: error_codes::INTERNAL_ERROR,
            message: "a bake is already running".into(),
            data: None,
        });
    }
    let updated = apply_params(&settings, params.as_ref())?;
    if *settings != updated {
        *settings = updated;
    }
    commands.trigger(BakeLightmaps);
    Ok(json!({ "started": true }))
}

fn status_method(In(_): In<Option<Value>>, status: Res<BakeStatus>) -> BrpResult {
    Ok(json!({
        "running": status.running,
        "phase": status.phase,
        "shots": status.shots,
        "unshot_fraction": status.unshot_fraction,
        "previews": status.previews,
        "completed": status.completed,
        "message": status.message,
    }))
}

fn cancel_method(
    In(_): In<Option<Value>>,
    mut commands: Commands,
    status: Res<BakeStatus>,
) -> BrpResult {
    if status.running {
        commands.trigger(CancelBake);
    }
    Ok(json!({ "cancelled": status.running }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_are_validated_and_applied() {
        let base = RadiositySettings::default();
        let applied = apply_params(
            &base,
            Some(
                &json!({"convergence": 0.01, "dome_frequency": 16, "mode": "indirect",
                "preview_every_shots": 0, "texels_per_unit": 32, "subdivision": "adaptive",
                "max_elements": 5000, "final_gather_rays": 64, "final_gather_scope": "cache"}),
            ),
        )
        .unwrap();
        assert_eq!(applied.convergence, 0.01);
        assert_eq!(applied.dome_frequency, 16);
        assert_eq!(applied.mode, BakeMode::Indirect);
        assert_eq!(applied.preview_every_shots, 0);
        assert_eq!(applied.texels_per_unit, Some(32.0));
        assert_eq!(applied.subdivision, SubdivisionMode::Adaptive);
        assert_eq!(applied.max_elements, 5000);
        let core = applied.bake_settings().refinement;
        assert_eq!(core.mode, crate::core::refine::SubdivisionMode::Adaptive);
        assert_eq!(core.max_elements, 5000);
        assert_eq!(applied.bake_settings().final_gather_rays, 64);
        assert_eq!(
            applied.bake_settings().final_gather_scope,
            crate::bake::GatherScope::Cache
        );
        assert_eq!(apply_params(&base, None).unwrap(), base);
        // A preset sets its knobs, and the params beside it refine them.
        let high = apply_params(
            &base,
            Some(&json!({"quality": "high", "dome_frequency": 16})),
        )
        .unwrap()
        .bake_settings();
        assert_eq!(high.solver.dome.frequency, 16);
        assert_eq!(
            high.final_gather_rays,
            Quality::High.settings().final_gather_rays
        );
        for bad in [
            json!([1]),
            json!({"convergence": "x"}),
            json!({"dome_frequency": 0}),
            json!({"mode": "both"}),
            json!({"texels_per_unit": -1}),
            json!({"subdivision": "fine"}),
            json!({"max_elements": 0}),
            json!({"final_gather_rays": -1}),
            json!({"final_gather_scope": "texels"}),
            json!({"colour": 1}),
            json!({"quality": "best"}),
        ] {
            let error = apply_params(&base, Some(&bad)).unwrap_err();
            assert_eq!(error.code, error_codes::INVALID_PARAMS, "{bad}");
        }
    }
}
