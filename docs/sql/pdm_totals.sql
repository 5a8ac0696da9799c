-- pdm_totals(run): every `pdm_scores` row of the run at path `run` with its totals derived.
--
-- `pdm_scores` stores the PDM sub-scores and the aggregation the run used; the totals are this
-- view of them. For each row the batch is [PDM-Closed, vocabulary entry 0 … k−1], as scored:
--
--   multiplicative_product = NC · DAC (· DDC where ddc_multiplicative)
--   masked progress        = progress_raw_m · multiplicative_product
--   EP                     = masked / max(masked over the batch), when that max > ep_threshold_m;
--                            otherwise 1 where multiplicative_product ≠ 0, else 0
--   score                  = multiplicative_product · (progress_weight·EP + ttc_weight·TTC
--                            + comfort_weight·C [+ ddc_weight·DDC where DDC is not multiplicative])
--                            / (the sum of those weights)
--
-- Rows of NAVSIM v2's extended score (extended_metrics, `scorer.formula = "navsim_v2_epdms"`):
--
--   multiplicative_product = NC · DAC · TLC · DDC
--   EP                     = least(greatest(progress_raw_m / max(masked), 0), 1) when that max
--                            > ep_threshold_m; otherwise 1
--   score (EPDMS)          = multiplicative_product · (progress_weight·EP + ttc_weight·TTC
--                            + lane_keeping_weight·LK + history_comfort_weight·HC
--                            [+ two_frame_extended_comfort_weight·EC where EC is not NULL])
--                            / (the sum of those weights)
--
-- The operations are NAVSIM's, in its order, so every number equals the scorer's own to the bit
-- (a test compares this view with the Rust derivation, operators::score_totals, on a real run).
--
-- Load it once per connection:  duckdb -init docs/sql/pdm_totals.sql
--                    or, Python:  con.execute(open('docs/sql/pdm_totals.sql').read())
-- then: SELECT scenario_id, score FROM pdm_totals('out/demo-run');

CREATE OR REPLACE MACRO pdm_multiplicative(nc, dac, ddc, tlc, ddc_multiplicative, extended) AS
    CASE WHEN extended THEN nc * dac * tlc * ddc
         WHEN ddc_multiplicative THEN nc * dac * ddc ELSE nc * dac END;

CREATE OR REPLACE MACRO pdm_weighted(ep, ttc, c, ddc, progress_weight, ttc_weight, comfort_weight,
                                     ddc_weight, ddc_multiplicative) AS
    CASE WHEN ddc_multiplicative
         THEN (progress_weight * ep + ttc_weight * ttc + comfort_weight * c)
              / (progress_weight + ttc_weight + comfort_weight + 0.0)
         ELSE (progress_weight * ep + ttc_weight * ttc + comfort_weight * c + ddc_weight * ddc)
              / (progress_weight + ttc_weight + comfort_weight + ddc_weight)
    END;

-- v2's weighted sum; `ec` NULL (no previous frame) drops EC and its weight.
CREATE OR REPLACE MACRO pdm_weighted_v2(ep, ttc, lk, hc, ec, progress_weight, ttc_weight, lane_keeping_weight,
                                        history_comfort_weight, ec_weight) AS
    CASE WHEN ec IS NULL
         THEN (progress_weight * ep + ttc_weight * ttc + lane_keeping_weight * lk + history_comfort_weight * hc)
              / (progress_weight + ttc_weight + lane_keeping_weight + history_comfort_weight)
         ELSE (progress_weight * ep + ttc_weight * ttc + lane_keeping_weight * lk + history_comfort_weight * hc
               + ec_weight * ec)
              / (progress_weight + ttc_weight + lane_keeping_weight + history_comfort_weight + ec_weight)
    END;

CREATE OR REPLACE MACRO pdm_ep(masked, product, best, ep_threshold_m) AS
    CASE WHEN best > ep_threshold_m THEN masked / best
         WHEN product = 0 THEN 0.0 ELSE 1.0 END;

CREATE OR REPLACE MACRO pdm_ep_v2(raw, best, ep_threshold_m) AS
    CASE WHEN best > ep_threshold_m THEN least(greatest(raw / best, 0.0), 1.0) ELSE 1.0 END;

CREATE OR REPLACE MACRO pdm_totals(run) AS TABLE
WITH products AS (
    -- The stored pdm_closed_score is derived again below, with the other totals.
    SELECT * EXCLUDE (pdm_closed_score),
        pdm_multiplicative(pdm_closed_no_at_fault_collisions, pdm_closed_drivable_area_compliance,
                           pdm_closed_driving_direction_compliance, pdm_closed_traffic_light_compliance,
                           ddc_multiplicative, extended_metrics)
            AS pdm_closed_multiplicative_product,
        list_transform(no_at_fault_collisions, lambda nc, i: pdm_multiplicative(
            nc, drivable_area_compliance[i], driving_direction_compliance[i], traffic_light_compliance[i],
            ddc_multiplicative, extended_metrics))
            AS multiplicative_product
    FROM read_parquet(run || '/pdm_scores/*/*.parquet')
), masked AS (
    SELECT *,
        pdm_closed_progress_raw_m * pdm_closed_multiplicative_product AS pdm_closed_masked_progress_m,
        list_transform(progress_raw_m, lambda p, i: p * multiplicative_product[i]) AS masked_progress_m
    FROM products
), best AS (
    SELECT *, greatest(pdm_closed_masked_progress_m, list_max(masked_progress_m)) AS best_masked_progress_m
    FROM masked
), progress AS (
    SELECT *,
        CASE WHEN extended_metrics
             THEN pdm_ep_v2(pdm_closed_progress_raw_m, best_masked_progress_m, ep_threshold_m)
             ELSE pdm_ep(pdm_closed_masked_progress_m, pdm_closed_multiplicative_product, best_masked_progress_m,
                         ep_threshold_m) END AS pdm_closed_ego_progress,
        CASE WHEN extended_metrics
             THEN list_transform(progress_raw_m, lambda p: pdm_ep_v2(p, best_masked_progress_m, ep_threshold_m))
             ELSE list_transform(masked_progress_m, lambda m, i: pdm_ep(m, multiplicative_product[i],
                    best_masked_progress_m, ep_threshold_m)) END AS ego_progress
    FROM best
)
SELECT * EXCLUDE (pdm_closed_masked_progress_m, masked_progress_m, best_masked_progress_m),
    pdm_closed_multiplicative_product * CASE WHEN extended_metrics
        THEN pdm_weighted_v2(pdm_closed_ego_progress, pdm_closed_time_to_collision_within_bound,
            pdm_closed_lane_keeping, pdm_closed_history_comfort, pdm_closed_two_frame_extended_comfort,
            progress_weight, ttc_weight, lane_keeping_weight, history_comfort_weight,
            two_frame_extended_comfort_weight)
        ELSE pdm_weighted(pdm_closed_ego_progress,
            pdm_closed_time_to_collision_within_bound, pdm_closed_comfort, pdm_closed_driving_direction_compliance,
            progress_weight, ttc_weight, comfort_weight, ddc_weight, ddc_multiplicative) END AS pdm_closed_score,
    CASE WHEN extended_metrics
        THEN list_transform(ego_progress, lambda ep, i: multiplicative_product[i] * pdm_weighted_v2(ep,
            time_to_collision_within_bound[i], lane_keeping[i], history_comfort[i],
            two_frame_extended_comfort[i], progress_weight, ttc_weight, lane_keeping_weight,
            history_comfort_weight, two_frame_extended_comfort_weight))
        ELSE list_transform(ego_progress, lambda ep, i: multiplicative_product[i] * pdm_weighted(ep,
            time_to_collision_within_bound[i], comfort[i], driving_direction_compliance[i],
            progress_weight, ttc_weight, comfort_weight, ddc_weight, ddc_multiplicative)) END AS score
FROM progress;
