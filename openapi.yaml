openapi: 3.1.0
info:
  title: multigrasp
  description: 'Grasp planning for multi-finger robot hands: one partial-view point cloud in, ranked collision-free
    grasps (wrist pose, pre-grasp, posture, grasp type) out. Units: metres, radians. Errors are application/problem+json.'
  version: 0.1.0
paths:
  /healthz:
    get:
      tags:
      - operations
      summary: Healthz
      description: 'Liveness: the process answers (never needs the token).'
      operationId: healthz_healthz_get
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
      security: []
  /readyz:
    get:
      tags:
      - operations
      summary: Readyz
      description: 'Readiness: models loaded, trial store open (never needs the token).'
      operationId: readyz_readyz_get
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Readiness'
        '503':
          description: Service Unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      security: []
  /v1/grasps:
    post:
      tags:
      - planning
      summary: Plan Grasps
      description: 'Plan ranked, collision-free grasps on one cloud.


        JSON (``cloud.points`` or ``cloud.points_b64``) or ``multipart/form-data`` (file

        ``cloud``: .npy/.ply/.pcd, plus a ``params`` JSON field). The body is exactly

        ``multigrasp plan --json``.'
      operationId: plan_grasps
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/PlanRequest'
          multipart/form-data:
            schema:
              $ref: '#/components/schemas/PlanMultipart'
            encoding:
              params:
                contentType: application/json
        required: true
      responses:
        '200':
          description: ranked grasps
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PlanResponse'
        '400':
          description: Bad Request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not Found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request Entity Too Large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported Media Type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Unprocessable Entity
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: Service Unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      security: []
  /grasps:
    post:
      tags:
      - planning
      summary: Plan Grasps (alias of POST /v1/grasps)
      description: 'Plan ranked, collision-free grasps on one cloud.


        JSON (``cloud.points`` or ``cloud.points_b64``) or ``multipart/form-data`` (file

        ``cloud``: .npy/.ply/.pcd, plus a ``params`` JSON field). The body is exactly

        ``multigrasp plan --json``.'
      operationId: plan_grasps_alias
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/PlanRequest'
          multipart/form-data:
            schema:
              $ref: '#/components/schemas/PlanMultipart'
            encoding:
              params:
                contentType: application/json
        required: true
      responses:
        '200':
          description: ranked grasps
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PlanResponse'
        '400':
          description: Bad Request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not Found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request Entity Too Large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported Media Type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Unprocessable Entity
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: Service Unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      security: []
  /v1/trials:
    post:
      tags:
      - trials
      summary: Post Trial
      description: 'Record one executed grasp''s outcome; durable (committed to disk) before the 2xx.


        ``representation``, the three indices and ``hand`` come from a returned grasp.'
      operationId: post_trial_v1_trials_post
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/TrialIn'
        required: true
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrialOut'
        '200':
          description: already stored (same trial_id)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrialOut'
        '400':
          description: Bad Request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not Found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '409':
          description: Conflict
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request Entity Too Large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported Media Type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Unprocessable Entity
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: Service Unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      security: []
  /v1/trials/{trial_id}:
    get:
      tags:
      - trials
      summary: Get Trial
      description: One stored trial, as it was posted (404 when no trial has that id).
      operationId: get_trial_v1_trials__trial_id__get
      security: []
      parameters:
      - name: trial_id
        in: path
        required: true
        schema:
          type: string
          minLength: 1
          maxLength: 128
          pattern: ^[A-Za-z0-9_.:-]+$
          title: Trial Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrialRecord'
        '404':
          description: Not Found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Unprocessable Entity
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: Service Unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
  /v1/hands:
    get:
      tags:
      - hands
      summary: List Hands
      description: The installed hand profiles.
      operationId: list_hands_v1_hands_get
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                items:
                  $ref: '#/components/schemas/HandSummary'
                type: array
                title: Response List Hands V1 Hands Get
        '503':
          description: Service Unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      security: []
  /v1/hands/{name}:
    get:
      tags:
      - hands
      summary: Get Hand Detail
      description: 'One hand: joints, actuators, grasp types and its full profile.'
      operationId: get_hand_detail_v1_hands__name__get
      security: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          title: Name
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/HandDetail'
        '404':
          description: Not Found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: Service Unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Unprocessable Entity
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
  /v1/models:
    get:
      tags:
      - hands
      summary: Get Models
      description: The representation model and each hand's decision model (if one is shipped).
      operationId: get_models_v1_models_get
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ModelsInfo'
        '503':
          description: Service Unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      security: []
  /metrics:
    get:
      tags:
      - operations
      summary: Metrics
      description: 'Prometheus metrics: requests, latency, planner stages, pool queue depth.'
      operationId: metrics_metrics_get
      responses:
        '200':
          description: Prometheus text
          content:
            text/plain:
              schema:
                type: string
        '503':
          description: Service Unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      security: []
  /v1/tracks:
    post:
      tags:
      - tracking
      summary: Create Track
      description: 'Plan on the first frame and track its best grasp (or the one nearest

        ``target.point``); the grasp comes back in ``frame`` (camera unless ``world``).'
      operationId: create_track
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/TrackCreate'
        required: true
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrackCreated'
        '400':
          description: Bad Request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not Found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request Entity Too Large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported Media Type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Unprocessable Entity
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: Service Unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      security: []
  /v1/tracks/{track_id}:
    post:
      tags:
      - tracking
      summary: Update Track
      description: 'Follow the track into the next frame: ``{grasp, similarity, lost, motion}``. With

        a moving camera send every frame''s ``camera_pose``.'
      operationId: update_track
      security: []
      parameters:
      - name: track_id
        in: path
        required: true
        schema:
          type: string
          title: Track Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrackUpdateOut'
        '400':
          description: Bad Request
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '404':
          description: Not Found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '413':
          description: Request Entity Too Large
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '415':
          description: Unsupported Media Type
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Unprocessable Entity
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '503':
          description: Service Unavailable
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/TrackUpdateIn'
    delete:
      tags:
      - tracking
      summary: Delete Track
      description: Forget a track (its place in the table is free at once).
      operationId: delete_track
      security: []
      parameters:
      - name: track_id
        in: path
        required: true
        schema:
          type: string
          title: Track Id
      responses:
        '204':
          description: Successful Response
        '404':
          description: Not Found
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
        '422':
          description: Unprocessable Entity
          content:
            application/problem+json:
              schema:
                $ref: '#/components/schemas/Problem'
components:
  schemas:
    BoxOut:
      properties:
        type:
          type: string
          const: box
          title: Type
        center:
          items:
            type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Center
        rotation:
          items:
            items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
          type: array
          maxItems: 3
          minItems: 3
          title: Rotation
        half_extents:
          items:
            type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Half Extents
      type: object
      required:
      - type
      - center
      - rotation
      - half_extents
      title: BoxOut
    CapsuleOut:
      properties:
        type:
          type: string
          const: capsule
          title: Type
        a:
          items:
            type: number
          type: array
          maxItems: 3
          minItems: 3
          title: A
        b:
          items:
            type: number
          type: array
          maxItems: 3
          minItems: 3
          title: B
        radius:
          type: number
          title: Radius
      type: object
      required:
      - type
      - a
      - b
      - radius
      title: CapsuleOut
    CloudIn:
      additionalProperties: false
      description: 'One point cloud, camera frame, metres: ``points`` or ``points_b64``, not both.'
      not:
        required:
        - colors
        - colors_b64
      oneOf:
      - not:
          required:
          - points_b64
        required:
        - points
      - not:
          required:
          - points
        required:
        - points_b64
      properties:
        points:
          description: N×3 coordinates (m), N ≥ 10
          items:
            items:
              maximum: 1000.0
              minimum: -1000.0
              type: number
            maxItems: 3
            minItems: 3
            type: array
          maxItems: 1500000
          minItems: 10
          title: Points
          type: array
        points_b64:
          description: base64 of N×3 little-endian float32 (12·N bytes, 16·N characters), row-major
          maxLength: 24000000
          minLength: 160
          pattern: ^(?:[A-Za-z0-9+/]{16})+$
          title: Points B64
          type: string
        colors:
          description: N×3 RGB in [0, 1], one per point
          items:
            items:
              maximum: 1
              minimum: 0
              type: number
            maxItems: 3
            minItems: 3
            type: array
          maxItems: 1500000
          title: Colors
          type: array
        colors_b64:
          description: base64 of N×3 little-endian float32 RGB in [0, 1], one per point
          maxLength: 24000000
          pattern: ^(?:[A-Za-z0-9+/]{16})+$
          title: Colors B64
          type: string
      title: CloudIn
      type: object
    DecisionInfo:
      properties:
        hand:
          type: string
          title: Hand
        name:
          anyOf:
          - type: string
          - type: 'null'
          title: Name
        card:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Card
          description: the model card, null without a model
      type: object
      required:
      - hand
      - name
      - card
      title: DecisionInfo
    Diagnostic:
      properties:
        code:
          type: string
          title: Code
          description: stable machine-readable code, e.g. confidence_cut
        message:
          type: string
          title: Message
        count:
          anyOf:
          - type: integer
          - type: number
          - type: 'null'
          title: Count
          description: the number the message is about
      type: object
      required:
      - code
      - message
      title: Diagnostic
      description: One reason or hint, in plain words, with the count behind it when there is one.
    FallbackGraspOut:
      properties:
        rank:
          type: integer
          title: Rank
          description: 1 = best
        score:
          type: number
          title: Score
          description: ranking score in [0, 1]
        antipodal_score:
          type: number
          title: Antipodal Score
          description: the parallel grasp's antipodal score in [0, 1]
        grasp_type:
          type: string
          title: Grasp Type
        grasp_type_index:
          type: integer
          title: Grasp Type Index
          description: c, index into the hand's grasp types
        angle_index:
          type: integer
          title: Angle Index
          description: a, in-plane angle θ = a·π/A
        depth_index:
          type: integer
          title: Depth Index
          description: d, index into the depths
        width:
          type: number
          title: Width
          description: 'contact width (m): the distance between the two contacts along the closing axis
            (grasp_pose''s y)'
        opening_width:
          type: number
          title: Opening Width
          description: 'opening width (m): the symmetric opening, centred on the grasp point, that clears
            both contacts (2 × the larger contact offset + margin); what the pre-shape opens to'
        depth:
          type: number
          title: Depth
          description: fingertip depth past the grasp point (m)
        grasp_pose:
          $ref: '#/components/schemas/Pose'
          description: 'the grasp frame at the grasp point: x = approach, y = closing (GraspNet convention)'
        hand_pose:
          $ref: '#/components/schemas/Pose'
          description: 'the hand profile''s wrist/flange frame at the grasp: origin at the arm flange
            face, +z toward the fingertips, +x the palm normal, +y the thumb''s side'
        pregrasp_hand_pose:
          $ref: '#/components/schemas/Pose'
          description: the same wrist/flange frame approach_distance back along the approach
        posture:
          $ref: '#/components/schemas/Postures'
        collision_free:
          type: boolean
          title: Collision Free
        representation:
          items:
            items:
              items:
                type: number
              type: array
            type: array
          type: array
          title: Representation
          description: A×D×2 seed representation
        geometry:
          anyOf:
          - items:
              anyOf:
              - $ref: '#/components/schemas/CapsuleOut'
              - $ref: '#/components/schemas/BoxOut'
            type: array
          - type: 'null'
          title: Geometry
          description: posed collision primitives (include_geometry)
        below_cut:
          type: boolean
          const: true
          title: Below Cut
          description: 'always true: the ranking predicts a failure'
      type: object
      required:
      - rank
      - score
      - antipodal_score
      - grasp_type
      - grasp_type_index
      - angle_index
      - depth_index
      - width
      - opening_width
      - depth
      - grasp_pose
      - hand_pose
      - pregrasp_hand_pose
      - posture
      - collision_free
      - representation
      - below_cut
      title: FallbackGraspOut
      description: A grasp from below the confidence cut (request option ``fallback``).
    GraspOut:
      properties:
        rank:
          type: integer
          title: Rank
          description: 1 = best
        score:
          type: number
          title: Score
          description: ranking score in [0, 1]
        antipodal_score:
          type: number
          title: Antipodal Score
          description: the parallel grasp's antipodal score in [0, 1]
        grasp_type:
          type: string
          title: Grasp Type
        grasp_type_index:
          type: integer
          title: Grasp Type Index
          description: c, index into the hand's grasp types
        angle_index:
          type: integer
          title: Angle Index
          description: a, in-plane angle θ = a·π/A
        depth_index:
          type: integer
          title: Depth Index
          description: d, index into the depths
        width:
          type: number
          title: Width
          description: 'contact width (m): the distance between the two contacts along the closing axis
            (grasp_pose''s y)'
        opening_width:
          type: number
          title: Opening Width
          description: 'opening width (m): the symmetric opening, centred on the grasp point, that clears
            both contacts (2 × the larger contact offset + margin); what the pre-shape opens to'
        depth:
          type: number
          title: Depth
          description: fingertip depth past the grasp point (m)
        grasp_pose:
          $ref: '#/components/schemas/Pose'
          description: 'the grasp frame at the grasp point: x = approach, y = closing (GraspNet convention)'
        hand_pose:
          $ref: '#/components/schemas/Pose'
          description: 'the hand profile''s wrist/flange frame at the grasp: origin at the arm flange
            face, +z toward the fingertips, +x the palm normal, +y the thumb''s side'
        pregrasp_hand_pose:
          $ref: '#/components/schemas/Pose'
          description: the same wrist/flange frame approach_distance back along the approach
        posture:
          $ref: '#/components/schemas/Postures'
        collision_free:
          type: boolean
          title: Collision Free
        representation:
          items:
            items:
              items:
                type: number
              type: array
            type: array
          type: array
          title: Representation
          description: A×D×2 seed representation
        geometry:
          anyOf:
          - items:
              anyOf:
              - $ref: '#/components/schemas/CapsuleOut'
              - $ref: '#/components/schemas/BoxOut'
            type: array
          - type: 'null'
          title: Geometry
          description: posed collision primitives (include_geometry)
      type: object
      required:
      - rank
      - score
      - antipodal_score
      - grasp_type
      - grasp_type_index
      - angle_index
      - depth_index
      - width
      - opening_width
      - depth
      - grasp_pose
      - hand_pose
      - pregrasp_hand_pose
      - posture
      - collision_free
      - representation
      title: GraspOut
      description: One ranked grasp; ``representation`` and the three indices are what a trial needs.
    GraspTypeOut:
      properties:
        index:
          type: integer
          title: Index
        name:
          type: string
          title: Name
        fingers:
          items:
            type: string
          type: array
          title: Fingers
        wrap:
          type: integer
          title: Wrap
      type: object
      required:
      - index
      - name
      - fingers
      - wrap
      title: GraspTypeOut
    HandDetail:
      properties:
        name:
          type: string
          title: Name
        description:
          type: string
          title: Description
        num_joints:
          type: integer
          title: Num Joints
        actuators:
          items:
            type: string
          type: array
          title: Actuators
        num_grasp_types:
          type: integer
          title: Num Grasp Types
        width_range:
          items:
            type: number
          type: array
          title: Width Range
          description: '[min, max] m'
        ranking:
          type: string
          enum:
          - decision-model
          - antipodal-prior
          title: Ranking
        joints:
          items:
            type: string
          type: array
          title: Joints
        grasp_types:
          items:
            $ref: '#/components/schemas/GraspTypeOut'
          type: array
          title: Grasp Types
        profile:
          additionalProperties: true
          type: object
          title: Profile
          description: the full profile (can be sent inline)
      type: object
      required:
      - name
      - description
      - num_joints
      - actuators
      - num_grasp_types
      - width_range
      - ranking
      - joints
      - grasp_types
      - profile
      title: HandDetail
    HandSummary:
      properties:
        name:
          type: string
          title: Name
        description:
          type: string
          title: Description
        num_joints:
          type: integer
          title: Num Joints
        actuators:
          items:
            type: string
          type: array
          title: Actuators
        num_grasp_types:
          type: integer
          title: Num Grasp Types
        width_range:
          items:
            type: number
          type: array
          title: Width Range
          description: '[min, max] m'
        ranking:
          type: string
          enum:
          - decision-model
          - antipodal-prior
          title: Ranking
      type: object
      required:
      - name
      - description
      - num_joints
      - actuators
      - num_grasp_types
      - width_range
      - ranking
      title: HandSummary
    Health:
      properties:
        status:
          type: string
          const: ok
          title: Status
        version:
          type: string
          title: Version
      type: object
      required:
      - status
      - version
      title: Health
    LookAgainOut:
      properties:
        frame:
          type: string
          enum:
          - camera
          - world
          title: Frame
        position:
          items:
            type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Position
          description: 'mean of the object points the image border cuts (m, in frame): move a wrist camera
            parallel to the table until its optical axis meets it, and plan again'
        cut_points:
          type: integer
          minimum: 1.0
          title: Cut Points
          description: object voxels (5 mm) on the image border
      type: object
      required:
      - frame
      - position
      - cut_points
      title: LookAgainOut
      description: Where a second view should look, for an empty answer (docs/api.md, "Plan response").
    ModelsInfo:
      properties:
        representation:
          $ref: '#/components/schemas/RepresentationInfo'
        decision:
          items:
            $ref: '#/components/schemas/DecisionInfo'
          type: array
          title: Decision
      type: object
      required:
      - representation
      - decision
      title: ModelsInfo
    ModelsOut:
      properties:
        representation:
          type: string
          title: Representation
        decision:
          anyOf:
          - type: string
          - type: 'null'
          title: Decision
        ranking:
          type: string
          enum:
          - decision-model
          - antipodal-prior
          - explore
          title: Ranking
      type: object
      required:
      - representation
      - decision
      - ranking
      title: ModelsOut
    PlanMultipart:
      additionalProperties: false
      description: '``POST /v1/grasps`` as ``multipart/form-data``: a cloud file plus JSON options.'
      properties:
        cloud:
          description: 'the cloud file: .npy (N×3 or N×6, no pickles), .ply or .pcd'
          format: binary
          title: Cloud
          type: string
        params:
          $ref: '#/components/schemas/PlanOptionsIn'
          description: the same options as the JSON body (no cloud), as a JSON part
      required:
      - cloud
      title: PlanMultipart
      type: object
    PlanOptionsIn:
      additionalProperties: false
      description: The planner options of docs/design.md §9 (derived from ``planning.options``).
      properties:
        hand:
          anyOf:
          - type: string
          - additionalProperties: true
            type: object
          default: inspire
          description: a shipped profile name (GET /v1/hands) or an inline profile
          title: Hand
        top_k:
          default: 10
          description: grasps returned
          maximum: 100
          minimum: 1
          title: Top K
          type: integer
        max_candidates:
          default: 500
          description: cells kept before the collision check
          maximum: 5000
          minimum: 1
          title: Max Candidates
          type: integer
        collision_check:
          default: true
          description: check the posed hand and its approach against the scene
          title: Collision Check
          type: boolean
        grasp_types:
          anyOf:
          - items:
              anyOf:
              - type: string
              - type: integer
            minItems: 1
            type: array
          - type: 'null'
          default: null
          description: allowed grasp types (names or indices); default all
          title: Grasp Types
        mode:
          default: exploit
          description: exploit ranks; explore = the paper's data-collection policy
          enum:
          - exploit
          - explore
          title: Mode
          type: string
        augment:
          default: 0
          description: random rigid copies of the cloud
          maximum: 10
          minimum: 0
          title: Augment
          type: integer
        include_geometry:
          default: false
          description: return posed collision primitives
          title: Include Geometry
          type: boolean
        seed:
          anyOf:
          - maximum: 9223372036854775807
            minimum: 0
            type: integer
          - type: 'null'
          default: null
          description: random seed
          title: Seed
        camera_pose:
          anyOf:
          - items:
              items:
                type: number
              maxItems: 4
              minItems: 4
              type: array
            maxItems: 4
            minItems: 4
            type: array
          - type: 'null'
          default: null
          description: 4×4 rigid camera→world transform (row-major)
          title: Camera Pose
        workspace:
          anyOf:
          - $ref: '#/components/schemas/WorkspaceIn'
          - type: 'null'
          default: null
          description: box {min, max} (m) the scene is cropped to; world frame with a pose
        frame:
          default: camera
          description: 'frame of every returned pose: camera (the cloud''s) or world (needs camera_pose)'
          enum:
          - camera
          - world
          title: Frame
          type: string
        num_seeds:
          default: 1024
          description: grasp points sampled
          maximum: 4096
          minimum: 16
          title: Num Seeds
          type: integer
        approach_distance:
          default: 0.1
          description: pre-grasp stand-off (m)
          maximum: 0.3
          minimum: 0.0
          title: Approach Distance
          type: number
        min_antipodal:
          default: 0.3
          description: 'exploit: lowest antipodal score ranked, and the contact check''s floor; 0 turns
            both off'
          maximum: 1.0
          minimum: 0.0
          title: Min Antipodal
          type: number
        centroid_scale:
          default: 0.06
          description: 'exploit: lever-arm weight scale (m), 1/(1+(d/scale)^2); 0 turns it off'
          maximum: 1.0
          minimum: 0.0
          title: Centroid Scale
          type: number
        antipodal_scale:
          default: 0.6
          description: 'exploit with a decision model: antipodal weight min(1, s/scale); 0: off'
          maximum: 1.0
          minimum: 0.0
          title: Antipodal Scale
          type: number
        min_score:
          anyOf:
          - maximum: 1.0
            minimum: 0.0
            type: number
          - type: 'null'
          default: null
          description: 'exploit: lowest ranking score returned, so no grasp may come back; default 0.5
            with a decision model (below it the model predicts a failure), 0 with the antipodal prior'
          title: Min Score
        thumb_side:
          default: true
          description: 'exploit: turn a grasp so the object''s centroid is on the thumb''s side'
          title: Thumb Side
          type: boolean
        unseen_check:
          default: true
          description: 'exploit: refuse fingers that reach into space the camera never saw'
          title: Unseen Check
          type: boolean
        contact_check:
          default: true
          description: 'exploit: re-measure the contacts on the raw points (min_antipodal)'
          title: Contact Check
          type: boolean
        second_pass:
          default: true
          description: 'exploit: top up from the seeds'' next cells when fewer than top_k pass'
          title: Second Pass
          type: boolean
        fallback:
          default: 0
          description: 'exploit: also return up to this many collision-free grasps from below the confidence
            cut, in their own list fallback_grasps (never in grasps; each marked below_cut): what a cell
            may try when nothing passes the cut; 0: none'
          maximum: 100
          minimum: 0
          title: Fallback
          type: integer
      title: PlanOptionsIn
      type: object
    PlanRequest:
      additionalProperties: false
      description: '``POST /v1/grasps`` as JSON: the cloud plus the options.'
      examples:
      - cloud:
          points:
          - - 0.01
            - -0.02
            - 0.61
          - - 0.012
            - -0.02
            - 0.612
          - - 0.014
            - -0.018
            - 0.611
        hand: inspire
        top_k: 5
        workspace:
          max:
          - 0.3
          - 0.3
          - 1.0
          min:
          - -0.3
          - -0.3
          - 0.2
      - cloud:
          points_b64: AAAAAAAAAAAAAAAA...
        mode: explore
        top_k: 10
      properties:
        hand:
          anyOf:
          - type: string
          - additionalProperties: true
            type: object
          default: inspire
          description: a shipped profile name (GET /v1/hands) or an inline profile
          title: Hand
        top_k:
          default: 10
          description: grasps returned
          maximum: 100
          minimum: 1
          title: Top K
          type: integer
        max_candidates:
          default: 500
          description: cells kept before the collision check
          maximum: 5000
          minimum: 1
          title: Max Candidates
          type: integer
        collision_check:
          default: true
          description: check the posed hand and its approach against the scene
          title: Collision Check
          type: boolean
        grasp_types:
          anyOf:
          - items:
              anyOf:
              - type: string
              - type: integer
            minItems: 1
            type: array
          - type: 'null'
          default: null
          description: allowed grasp types (names or indices); default all
          title: Grasp Types
        mode:
          default: exploit
          description: exploit ranks; explore = the paper's data-collection policy
          enum:
          - exploit
          - explore
          title: Mode
          type: string
        augment:
          default: 0
          description: random rigid copies of the cloud
          maximum: 10
          minimum: 0
          title: Augment
          type: integer
        include_geometry:
          default: false
          description: return posed collision primitives
          title: Include Geometry
          type: boolean
        seed:
          anyOf:
          - maximum: 9223372036854775807
            minimum: 0
            type: integer
          - type: 'null'
          default: null
          description: random seed
          title: Seed
        camera_pose:
          anyOf:
          - items:
              items:
                type: number
              maxItems: 4
              minItems: 4
              type: array
            maxItems: 4
            minItems: 4
            type: array
          - type: 'null'
          default: null
          description: 4×4 rigid camera→world transform (row-major)
          title: Camera Pose
        workspace:
          anyOf:
          - $ref: '#/components/schemas/WorkspaceIn'
          - type: 'null'
          default: null
          description: box {min, max} (m) the scene is cropped to; world frame with a pose
        frame:
          default: camera
          description: 'frame of every returned pose: camera (the cloud''s) or world (needs camera_pose)'
          enum:
          - camera
          - world
          title: Frame
          type: string
        num_seeds:
          default: 1024
          description: grasp points sampled
          maximum: 4096
          minimum: 16
          title: Num Seeds
          type: integer
        approach_distance:
          default: 0.1
          description: pre-grasp stand-off (m)
          maximum: 0.3
          minimum: 0.0
          title: Approach Distance
          type: number
        min_antipodal:
          default: 0.3
          description: 'exploit: lowest antipodal score ranked, and the contact check''s floor; 0 turns
            both off'
          maximum: 1.0
          minimum: 0.0
          title: Min Antipodal
          type: number
        centroid_scale:
          default: 0.06
          description: 'exploit: lever-arm weight scale (m), 1/(1+(d/scale)^2); 0 turns it off'
          maximum: 1.0
          minimum: 0.0
          title: Centroid Scale
          type: number
        antipodal_scale:
          default: 0.6
          description: 'exploit with a decision model: antipodal weight min(1, s/scale); 0: off'
          maximum: 1.0
          minimum: 0.0
          title: Antipodal Scale
          type: number
        min_score:
          anyOf:
          - maximum: 1.0
            minimum: 0.0
            type: number
          - type: 'null'
          default: null
          description: 'exploit: lowest ranking score returned, so no grasp may come back; default 0.5
            with a decision model (below it the model predicts a failure), 0 with the antipodal prior'
          title: Min Score
        thumb_side:
          default: true
          description: 'exploit: turn a grasp so the object''s centroid is on the thumb''s side'
          title: Thumb Side
          type: boolean
        unseen_check:
          default: true
          description: 'exploit: refuse fingers that reach into space the camera never saw'
          title: Unseen Check
          type: boolean
        contact_check:
          default: true
          description: 'exploit: re-measure the contacts on the raw points (min_antipodal)'
          title: Contact Check
          type: boolean
        second_pass:
          default: true
          description: 'exploit: top up from the seeds'' next cells when fewer than top_k pass'
          title: Second Pass
          type: boolean
        fallback:
          default: 0
          description: 'exploit: also return up to this many collision-free grasps from below the confidence
            cut, in their own list fallback_grasps (never in grasps; each marked below_cut): what a cell
            may try when nothing passes the cut; 0: none'
          maximum: 100
          minimum: 0
          title: Fallback
          type: integer
        cloud:
          $ref: '#/components/schemas/CloudIn'
      required:
      - cloud
      title: PlanRequest
      type: object
    PlanResponse:
      properties:
        request_id:
          type: string
          title: Request Id
        hand:
          type: string
          title: Hand
        frame:
          type: string
          enum:
          - camera
          - world
          title: Frame
          description: the frame of every returned pose
        grasps:
          items:
            $ref: '#/components/schemas/GraspOut'
          type: array
          title: Grasps
        fallback_grasps:
          items:
            $ref: '#/components/schemas/FallbackGraspOut'
          type: array
          title: Fallback Grasps
          description: 'with the request option fallback: N, up to N collision-free grasps from below
            the confidence cut (never in grasps); empty otherwise'
        look_again:
          anyOf:
          - $ref: '#/components/schemas/LookAgainOut'
          - type: 'null'
          description: 'for an empty answer where the image border cuts an object: where a second view
            (a camera that can move) should look; null otherwise'
        diagnostics:
          items:
            $ref: '#/components/schemas/Diagnostic'
          type: array
          title: Diagnostics
          description: why the answer is what it is; never empty when grasps is empty
        timing_ms:
          additionalProperties:
            type: number
          type: object
          title: Timing Ms
          description: per planner stage and total (ms)
        models:
          $ref: '#/components/schemas/ModelsOut'
      type: object
      required:
      - request_id
      - hand
      - frame
      - grasps
      - fallback_grasps
      - diagnostics
      - timing_ms
      - models
      title: PlanResponse
      description: The body of ``POST /v1/grasps``, identical to ``multigrasp plan --json``.
    Pose:
      properties:
        frame:
          type: string
          enum:
          - camera
          - world
          title: Frame
          description: the frame the pose is in
        position:
          items:
            type: number
          type: array
          maxItems: 3
          minItems: 3
          title: Position
          description: m
        rotation:
          items:
            items:
              type: number
            type: array
            maxItems: 3
            minItems: 3
          type: array
          maxItems: 3
          minItems: 3
          title: Rotation
          description: 3×3, columns are the frame's axes
        quaternion:
          items:
            type: number
          type: array
          maxItems: 4
          minItems: 4
          title: Quaternion
          description: the same rotation as a unit quaternion [x, y, z, w]
      type: object
      required:
      - frame
      - position
      - rotation
      - quaternion
      title: Pose
      description: 'A rigid pose in ``frame``: the camera (cloud) frame, or the world through camera_pose.'
    Posture:
      properties:
        joints:
          additionalProperties:
            type: number
          type: object
          title: Joints
        actuators:
          additionalProperties:
            type: number
          type: object
          title: Actuators
      type: object
      required:
      - joints
      - actuators
      title: Posture
      description: 'A hand posture: joint angles (rad, by joint) and device units (by actuator).'
    Postures:
      properties:
        preshape:
          $ref: '#/components/schemas/Posture'
        grasp:
          $ref: '#/components/schemas/Posture'
      type: object
      required:
      - preshape
      - grasp
      title: Postures
    Problem:
      description: '``application/problem+json`` (RFC 9457) body of every error.'
      examples:
      - code: invalid_cloud
        detail: cloud has 1 points; at least 10 are needed
        status: 422
        title: Unprocessable Content
        type: urn:multigrasp:problem:invalid_cloud
      properties:
        type:
          title: Type
          type: string
        title:
          title: Title
          type: string
        status:
          title: Status
          type: integer
        detail:
          title: Detail
          type: string
        code:
          title: Code
          type: string
      required:
      - type
      - title
      - status
      - detail
      - code
      title: Problem
      type: object
    Readiness:
      properties:
        ready:
          type: boolean
          title: Ready
        hands:
          items:
            type: string
          type: array
          title: Hands
        pool_size:
          type: integer
          title: Pool Size
        in_flight:
          type: integer
          title: In Flight
        queue_depth:
          type: integer
          title: Queue Depth
        queue_size:
          type: integer
          title: Queue Size
      type: object
      required:
      - ready
      - hands
      - pool_size
      - in_flight
      - queue_depth
      - queue_size
      title: Readiness
    RepresentationInfo:
      properties:
        name:
          type: string
          title: Name
        num_angles:
          type: integer
          title: Num Angles
          description: A
        depths:
          items:
            type: number
          type: array
          title: Depths
          description: D depths (m)
      type: object
      required:
      - name
      - num_angles
      - depths
      title: RepresentationInfo
    TargetIn:
      additionalProperties: false
      description: 'Where the tracked grasp should be: the plan''s grasp nearest this point.'
      properties:
        point:
          description: 'm, in the request''s frame (world with frame: world)'
          items:
            type: number
          maxItems: 3
          minItems: 3
          title: Point
          type: array
      required:
      - point
      title: TargetIn
      type: object
    TrackCreate:
      additionalProperties: false
      description: '``POST /v1/tracks``: plan on the first frame and start tracking one grasp.'
      properties:
        cloud:
          $ref: '#/components/schemas/CloudIn'
        hand:
          anyOf:
          - type: string
          - additionalProperties: true
            type: object
          default: inspire
          description: a shipped profile name (GET /v1/hands) or an inline profile
          title: Hand
        camera_pose:
          anyOf:
          - items:
              items:
                type: number
              maxItems: 4
              minItems: 4
              type: array
            maxItems: 4
            minItems: 4
            type: array
          - type: 'null'
          default: null
          description: 4×4 rigid camera→world transform (row-major) of this frame
          title: Camera Pose
        workspace:
          anyOf:
          - $ref: '#/components/schemas/WorkspaceIn'
          - type: 'null'
          default: null
        target:
          anyOf:
          - $ref: '#/components/schemas/TargetIn'
          - type: 'null'
          default: null
          description: 'default: the best grasp'
        frame:
          default: camera
          description: frame of every returned pose (world needs camera_pose)
          enum:
          - camera
          - world
          title: Frame
          type: string
      required:
      - cloud
      title: TrackCreate
      type: object
    TrackCreated:
      properties:
        track_id:
          type: string
          title: Track Id
        grasp:
          $ref: '#/components/schemas/GraspOut'
      type: object
      required:
      - track_id
      - grasp
      title: TrackCreated
    TrackUpdateIn:
      additionalProperties: false
      description: '``POST /v1/tracks/{track_id}``: the next frame (with a moving camera, its pose).'
      properties:
        cloud:
          $ref: '#/components/schemas/CloudIn'
        camera_pose:
          anyOf:
          - items:
              items:
                type: number
              maxItems: 4
              minItems: 4
              type: array
            maxItems: 4
            minItems: 4
            type: array
          - type: 'null'
          default: null
          description: '4×4 camera→world of this frame; default: the last one given'
          title: Camera Pose
      required:
      - cloud
      title: TrackUpdateIn
      type: object
    TrackUpdateOut:
      properties:
        grasp:
          $ref: '#/components/schemas/GraspOut'
          description: the tracked grasp now (the prediction when lost)
        similarity:
          type: number
          maximum: 1.0
          minimum: 0.0
          title: Similarity
          description: of the associated representation
        lost:
          type: boolean
          title: Lost
          description: nothing similar near the predicted grasp
        motion:
          items:
            items:
              type: number
            type: array
            maxItems: 4
            minItems: 4
          type: array
          maxItems: 4
          minItems: 4
          title: Motion
          description: 4×4 world-frame motion of the target since last frame
      type: object
      required:
      - grasp
      - similarity
      - lost
      - motion
      title: TrackUpdateOut
    TrialIn:
      additionalProperties: false
      description: One executed grasp and its outcome (docs/design.md §12); the indices come from the
        grasp.
      examples:
      - angle_index: 3
        depth_index: 1
        grasp_type_index: 4
        hand: inspire
        metadata:
          object: mug
          operator: lab-a
        representation:
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        - - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
          - - 0.8
            - 0.04
        source: real
        success: true
        trial_id: cell3-2024-05-01-0001
      properties:
        trial_id:
          anyOf:
          - maxLength: 128
            minLength: 1
            pattern: ^[A-Za-z0-9_.:-]+$
            type: string
          - type: 'null'
          default: null
          description: client-chosen id; a retried POST with the same id is stored once
          title: Trial Id
        hand:
          description: the `hand` of the plan response
          maxLength: 128
          minLength: 1
          title: Hand
          type: string
        representation:
          description: A×D×2 = 12×5×2, from the grasp
          items:
            items:
              items:
                type: number
              maxItems: 2
              minItems: 2
              type: array
            maxItems: 5
            minItems: 5
            type: array
          maxItems: 12
          minItems: 12
          title: Representation
          type: array
        angle_index:
          maximum: 11
          minimum: 0
          title: Angle Index
          type: integer
        depth_index:
          maximum: 4
          minimum: 0
          title: Depth Index
          type: integer
        grasp_type_index:
          description: below the hand's number of grasp types
          minimum: 0
          title: Grasp Type Index
          type: integer
        success:
          title: Success
          type: boolean
        source:
          default: real
          enum:
          - sim
          - real
          title: Source
          type: string
        request_id:
          anyOf:
          - maxLength: 128
            type: string
          - type: 'null'
          default: null
          description: the plan's request_id
          title: Request Id
        metadata:
          additionalProperties: true
          description: free JSON metadata
          title: Metadata
          type: object
      required:
      - hand
      - representation
      - angle_index
      - depth_index
      - grasp_type_index
      - success
      title: TrialIn
      type: object
    TrialOut:
      properties:
        trial_id:
          type: string
          maxLength: 128
          minLength: 1
          pattern: ^[A-Za-z0-9_.:-]+$
          title: Trial Id
        created:
          type: boolean
          title: Created
          description: false when the trial_id was already stored
        hand:
          type: string
          title: Hand
        count:
          type: integer
          title: Count
          description: trials stored for this hand
      type: object
      required:
      - trial_id
      - created
      - hand
      - count
      title: TrialOut
    TrialRecord:
      properties:
        trial_id:
          type: string
          maxLength: 128
          minLength: 1
          pattern: ^[A-Za-z0-9_.:-]+$
          title: Trial Id
        hand:
          type: string
          title: Hand
        representation:
          items:
            items:
              items:
                type: number
              type: array
            type: array
          type: array
          title: Representation
          description: A×D×2
        angle_index:
          type: integer
          title: Angle Index
        depth_index:
          type: integer
          title: Depth Index
        grasp_type_index:
          type: integer
          title: Grasp Type Index
        success:
          type: boolean
          title: Success
        source:
          type: string
          title: Source
        request_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Request Id
        metadata:
          additionalProperties: true
          type: object
          title: Metadata
      type: object
      required:
      - trial_id
      - hand
      - representation
      - angle_index
      - depth_index
      - grasp_type_index
      - success
      - source
      - request_id
      - metadata
      title: TrialRecord
      description: '``GET /v1/trials/{trial_id}``: one stored trial as it was posted, plus its id.'
    WorkspaceIn:
      additionalProperties: false
      description: 'An axis-aligned box (m): world frame when ``camera_pose`` is given, else cloud frame.'
      properties:
        min:
          items:
            type: number
          maxItems: 3
          minItems: 3
          title: Min
          type: array
        max:
          items:
            type: number
          maxItems: 3
          minItems: 3
          title: Max
          type: array
      required:
      - min
      - max
      title: WorkspaceIn
      type: object
