openapi: 3.1.0
info:
  title: flashmat capture API
  version: 1.0.0
  license: {name: MIT, identifier: MIT}
  summary: One phone flash photo of a flat material in, SVBRDF maps out.
  description: |
    Upload a photo of a flat material taken with the phone's flash, fronto-parallel. The server
    queues it, runs the network (Deschaintre et al. 2018) on a worker, and stores four maps for a
    Cook-Torrance/GGX BRDF: normal, diffuse, roughness and specular, plus the network's input
    and preview renders.

    Captures are asynchronous: `POST /v1/captures` answers `202` once the upload is stored
    durably; poll `GET /v1/captures/{id}` until `state` is `done` (or `failed`), then download.

    Errors are `application/problem+json` (RFC 9457). `type` is a stable URI
    `urn:flashmat:problem:<slug>`; clients switch on it, not on `detail`. Every response carries
    `X-Request-Id` (a valid incoming one is kept); problems repeat it as `request_id`.

    Authentication: when the server has API keys, send `Authorization: Bearer <key>`. Each
    capture belongs to its key's tenant; another tenant's capture answers 404. Health routes
    need no key.

    Web pages on other origins: when the operator lists their origins (`--cors-origins`), every
    answer to such a page carries `Access-Control-Allow-Origin` (errors too) and exposes
    Location, ETag, Retry-After and X-Request-Id; `OPTIONS` on any path answers its methods
    and, to a listed origin's preflight, the headers a page may send (Authorization,
    Content-Type, Idempotency-Key, If-None-Match, X-Request-Id). Off by default.

    Uploads must carry `Content-Length` (chunked bodies and `Content-Encoding` are refused) and
    stay under the server's body limit (25 MiB by default). In production the service sits
    behind a reverse proxy (deploy/nginx/flashmat.conf) that terminates TLS.

    Problem types (slug, status, meaning); a failed capture reports its problem in `error`
    with the same types:
    - bad-request 400: malformed HTTP (or a body on a GET)
    - invalid-parameter 400: a query parameter, form field or header; `parameter` names it
    - empty-input 400: no photo bytes (or no `photo` form part)
    - unauthorized 401: missing, malformed or unknown API key (with WWW-Authenticate)
    - not-found 404: no such route, capture (or another tenant's), map or preview
    - method-not-allowed 405
    - request-timeout 408
    - capture-not-ready 409: outputs of a queued or running capture (with Retry-After)
    - capture-failed 409: outputs of a failed capture
    - length-required 411: no Content-Length, or a chunked body (never accepted)
    - payload-too-large 413: over the server's body limit
    - uri-too-long 414
    - unsupported-media-type 415: not image/jpeg, image/png, image/heic (or image/heif) or
      multipart/form-data
    - unsupported-content-encoding 415: a compressed body
    - header-fields-too-large 431: more than 100 header fields or 64 KiB of them
    - not-an-image 415: bytes that no decoder recognises
    - corrupt-image 422: a JPEG or PNG that does not decode (truncated, say)
    - image-too-large 422: declared pixels over the server's limit
    - image-too-small 422: too few pixels left after cropping to the field of view
    - invalid-argument 422: photo parameters inconsistent with this photo
    - unsupported 422: a valid request this server cannot serve (a HEIC more elongated than
      4:1, say)
    - idempotency-key-reused 422: the key came with a different photo or parameters
    - internal 500: the server failed; the detail is generic, the log has the rest
    - processing-failed 500: the capture failed on the server
    - processing-crashed 500: the capture stopped the server repeatedly and is not retried
    - insufficient-storage 507: the database (or its disk, or --db-max-mb) is full (with
      Retry-After); deleting captures frees space
    - queue-full 503: too many captures waiting (with Retry-After)
    - shutting-down 503: the server is draining (with Retry-After)
    - overloaded 503: every HTTP thread is busy with active clients and the connection
      backlog is full (answered at once, before the request is read), or an upload waited
      too long for memory to decode its photo (--decode-budget-mb); with Retry-After
    - store-unavailable 503: the database cannot be reached (a PostgreSQL restart, say);
      with Retry-After. Nothing accepted is lost: retry the request
    - not-ready 503: /readyz only
    Answered by the reverse proxy (deploy/nginx/flashmat.conf) in the same format:
    - rate-limited 429: the client's request rate is over the proxy's limit (with Retry-After)
    - forbidden 403: a route kept internal (/metrics from outside the scrapers' networks)
    - upstream-unavailable 502: the server did not answer the proxy (with Retry-After)
    - upstream-timeout 504: the server took longer than the proxy waits (with Retry-After)
    - not-found 404 and payload-too-large 413 as above, for routes and bodies refused there
servers:
  - url: http://127.0.0.1:8080
security:
  - {}
  - bearer: []
tags:
  - name: captures
    description: Upload photos, follow and list captures, delete them.
  - name: outputs
    description: The maps, the network's input, previews, re-renders and exports of a done capture.
  - name: operations
    description: Liveness, readiness, metrics and this document; no key needed.
  - name: web
    description: The web app's pages, served from the server binary; no key needed.
paths:
  /v1/captures:
    post:
      tags: [captures]
      operationId: createCapture
      summary: Upload a photo and queue a capture
      description: |
        The photo is the raw body (`image/jpeg`, `image/png` or `image/heic`; HEIC's own
        rotation is applied, its EXIF focal length used as for JPEG), or the `photo` part of
        `multipart/form-data` whose other (non-file) parts are parameters. Parameters may also
        be query parameters; unknown or repeated parameters are refused. The photo is decoded
        and validated before the answer, so bad photos fail here, not later.

        An identical photo with identical parameters returns the tenant's existing capture
        (`200`) unless that one failed. With `Idempotency-Key`, a retry of the same request
        returns the same capture (`202`, `Idempotent-Replayed: true`); the same key with a
        different photo or parameters is refused (422). Keys are remembered for 24 hours.
      parameters:
        - $ref: '#/components/parameters/FovDegrees'
        - $ref: '#/components/parameters/FocalLength'
        - $ref: '#/components/parameters/Linear'
        - $ref: '#/components/parameters/Resolution'
        - $ref: '#/components/parameters/Symmetries'
        - $ref: '#/components/parameters/CaptureName'
        - $ref: '#/components/parameters/Tileable'
        - $ref: '#/components/parameters/Refine'
        - name: Idempotency-Key
          in: header
          required: false
          schema: {type: string, minLength: 1, maxLength: 255}
      requestBody:
        required: true
        content:
          image/jpeg:
            schema: {type: string, format: binary}
          image/png:
            schema: {type: string, format: binary}
          image/heic:
            schema: {type: string, format: binary}
          image/heif:
            schema: {type: string, format: binary}
          multipart/form-data:
            schema:
              type: object
              required: [photo]
              properties:
                photo: {type: string, format: binary}
                fov_degrees: {type: number}
                focal_length_35mm: {type: number}
                linear: {type: boolean}
                resolution: {type: integer}
                symmetries: {type: integer, enum: [1, 2, 4, 8]}
                name: {type: string, minLength: 1, maxLength: 200}
                tileable: {type: boolean}
                refine: {type: integer, minimum: 0, maximum: 64}
      responses:
        '202':
          description: Accepted and stored; processing is queued.
          headers:
            Location: {schema: {type: string}, description: The capture's URL.}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Capture'}
        '200':
          description: The same photo and parameters were already captured; this is that capture.
          headers:
            Location: {schema: {type: string}}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Capture'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '411': {$ref: '#/components/responses/Problem'}
        '413': {$ref: '#/components/responses/Problem'}
        '415': {$ref: '#/components/responses/Problem'}
        '422': {$ref: '#/components/responses/Problem'}
        '503': {$ref: '#/components/responses/Unavailable'}
    get:
      tags: [captures]
      operationId: listCaptures
      summary: List the tenant's captures, newest first
      parameters:
        - name: limit
          in: query
          schema: {type: integer, minimum: 1, maximum: 100, default: 20}
        - name: cursor
          in: query
          description: The `next_cursor` of the previous page.
          schema: {type: string}
      responses:
        '200':
          description: One page.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/CaptureList'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
  /v1/captures/{id}:
    parameters:
      - $ref: '#/components/parameters/CaptureId'
    get:
      tags: [captures]
      operationId: getCapture
      summary: A capture's state, timings, parameters and links
      responses:
        '200':
          description: The capture.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Capture'}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
    delete:
      tags: [captures]
      operationId: deleteCapture
      summary: Delete a capture and everything stored for it
      responses:
        '204': {description: Deleted.}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
  /v1/captures/{id}/maps/{map}.png:
    parameters:
      - $ref: '#/components/parameters/CaptureId'
      - name: map
        in: path
        required: true
        schema: {type: string, enum: [normal, diffuse, roughness, specular, height, ao]}
    get:
      tags: [outputs]
      operationId: getMap
      summary: One SVBRDF map, or a map derived from the normals, as PNG
      description: |
        8-bit PNG. normal: (n + 1) / 2, tangent space, +z out of the plane, OpenGL (+y up);
        diffuse and specular: albedo, sRGB-encoded as glTF expects; roughness: GGX roughness
        (alpha = r^2), linear grey.

        Derived from the normal map on request: height, the surface integrated from the
        normals (Frankot-Chellappa), 16-bit grey from its lowest (0) to its highest (65535)
        point, the range in plane units (the plane is 2 units wide) in the
        `Flashmat-Height-Range` header ("min max") and the PNG's `flashmat:height-range`
        tEXt chunk; ao, ambient occlusion from that height, linear 8-bit grey (255 = open
        sky). Both are also in maps.zip.
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200': {$ref: '#/components/responses/Png'}
        '304': {$ref: '#/components/responses/NotModified'}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
  /v1/captures/{id}/input.png:
    parameters:
      - $ref: '#/components/parameters/CaptureId'
    get:
      tags: [outputs]
      operationId: getInput
      summary: The network's input (the cropped, resized photo), sRGB PNG
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200': {$ref: '#/components/responses/Png'}
        '304': {$ref: '#/components/responses/NotModified'}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
  /v1/captures/{id}/maps.zip:
    parameters:
      - $ref: '#/components/parameters/CaptureId'
    get:
      tags: [outputs]
      operationId: getMapsZip
      summary: All maps, the input and capture.json (the capture and the map conventions)
      description: |
        capture.json holds the capture resource's fields, as GET /v1/captures/{id} returns
        them, plus `maps` (what each file holds), `brdf`, `plane` and
        `height_range_plane_units`: the same document `flashmat download -o` and the offline
        `flashmat capture` write beside the maps.
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: A ZIP archive (stored entries).
          headers:
            ETag: {schema: {type: string}}
          content:
            application/zip:
              schema: {type: string, format: binary}
        '304': {$ref: '#/components/responses/NotModified'}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
  /v1/captures/{id}/export:
    parameters:
      - $ref: '#/components/parameters/CaptureId'
    get:
      tags: [outputs]
      operationId: exportCapture
      summary: The maps in a format other tools import
      description: |
        `glb`: glTF 2.0 binary, one square plane 1 m wide facing +Z with the material
        (metallic-roughness with KHR_materials_specular for the dielectric specular), every
        texture embedded as PNG. A texel is read as metal when its specular is bright and its
        diffuse dark (core/include/flashmat/export/export.h states the rule); dielectrics keep F0
        through the specular extension. Validated by the Khronos glTF validator in the tests.

        The PNG sets come as a zip (ID-FORMAT.zip), named after the capture's `name` (else its
        id); colour textures carry an sRGB chunk, data textures gAMA 1.0; height is 16-bit:
        `mtlx`: a MaterialX 1.38 standard_surface document with base_color, metalness,
        roughness, specular_color and normal PNGs beside it; `unreal`: T_NAME_BaseColor,
        T_NAME_Normal (DirectX), T_NAME_ORM (R occlusion, G roughness, B metalness),
        T_NAME_Height; `unity`: NAME_Albedo, NAME_MetallicSmoothness (A = 1 - roughness),
        NAME_Normal (OpenGL), NAME_Occlusion, NAME_Height; `blender`: base_color, metallic,
        roughness, normal (OpenGL), specular, ao, height.
      parameters:
        - name: format
          in: query
          required: true
          schema: {type: string, enum: [glb, mtlx, unreal, unity, blender]}
        - name: bits
          in: query
          description: >-
            PNG depth of a PNG set: 8, or 16 (ID-FORMAT-16bit.zip), made from the capture's
            stored 16-bit planes rather than its 8-bit map PNGs, so normals and roughness keep
            what 8 bits round away. glb embeds 8-bit PNGs only (16 is a 400).
          schema: {type: integer, enum: [8, 16], default: 8}
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200':
          description: The exported file, as an attachment named after the capture.
          headers:
            ETag: {schema: {type: string}}
          content:
            model/gltf-binary:
              schema: {type: string, format: binary}
            application/zip:
              schema: {type: string, format: binary}
        '304': {$ref: '#/components/responses/NotModified'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
  /v1/captures/{id}/render.png:
    parameters:
      - $ref: '#/components/parameters/CaptureId'
    get:
      tags: [outputs]
      operationId: renderCapture
      summary: Re-render the stored SVBRDF under a point light
      description: |
        Coordinates are in units of the material plane, which spans [-1,1]^2 at z = 0 (+x right,
        +y up the image). The default light and camera are the capture's own: co-located at
        (0, 0, 2.1445), where a 50 degree field of view covers the plane. Linear radiance is
        clipped to [0,1] and sRGB-encoded.
      parameters:
        - name: light
          in: query
          description: Point light position `x,y,z`, z >= 0.01, each within +-100.
          schema: {type: string, example: '-3,0,0.8'}
        - name: view
          in: query
          description: Camera position `x,y,z`, same rules.
          schema: {type: string}
        - name: intensity
          in: query
          description: Radiant intensity; default makes a white diffuse texel at the centre ~1.
          schema: {type: number, exclusiveMinimum: 0, maximum: 1000000}
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200': {$ref: '#/components/responses/Png'}
        '304': {$ref: '#/components/responses/NotModified'}
        '400': {$ref: '#/components/responses/Problem'}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
  /v1/captures/{id}/renders/{preview}.png:
    parameters:
      - $ref: '#/components/parameters/CaptureId'
      - name: preview
        in: path
        required: true
        description: |
          flash: the capture's own flash; raking: a low light from the left (about 15 degrees
          above the plane) that shows relief; top: light from the top edge at 45 degrees;
          tiled: the flash over 2 x 2 copies of the maps, at twice their size (seams show,
          unless the capture was tileable).
        schema: {type: string, enum: [flash, raking, top, tiled]}
    get:
      tags: [outputs]
      operationId: getPreview
      summary: A fixed preview render, made when the capture finished
      parameters:
        - $ref: '#/components/parameters/IfNoneMatch'
      responses:
        '200': {$ref: '#/components/responses/Png'}
        '304': {$ref: '#/components/responses/NotModified'}
        '401': {$ref: '#/components/responses/Problem'}
        '404': {$ref: '#/components/responses/Problem'}
        '409': {$ref: '#/components/responses/Problem'}
  /v1/openapi.yaml:
    get:
      tags: [operations]
      operationId: getOpenApi
      summary: This document
      security: [{}]
      responses:
        '200':
          description: OpenAPI 3.1 YAML.
          content:
            application/yaml:
              schema: {type: string}
  /healthz:
    get:
      tags: [operations]
      operationId: health
      summary: Liveness; 200 while the process serves
      security: [{}]
      responses:
        '200':
          description: Alive.
          content:
            application/json:
              schema:
                type: object
                properties:
                  status: {type: string, const: ok}
  /readyz:
    get:
      tags: [operations]
      operationId: ready
      summary: Readiness; model loaded, database writable, accepting, queue not full
      description: |
        `model_trained` is false when the server runs an untrained network (started with
        --allow-untrained and no weights) or a fake engine: maps are then not meaningful.
        503 is a problem whose `readiness` member holds the same checks.
      security: [{}]
      responses:
        '200':
          description: Ready.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Readiness'}
        '503':
          description: Not ready.
          content:
            application/problem+json:
              schema:
                allOf:
                  - $ref: '#/components/schemas/Problem'
                  - type: object
                    properties:
                      readiness: {$ref: '#/components/schemas/Readiness'}
  /metrics:
    get:
      tags: [operations]
      operationId: metrics
      summary: Prometheus metrics (text exposition format 0.0.4)
      description: |
        flashmat_http_requests_total{route,method,status},
        flashmat_http_request_duration_seconds{route,method} (histogram),
        flashmat_capture_stage_duration_seconds{stage} (histogram; stage inference is the
        network), flashmat_jobs_total{outcome}, flashmat_queue_depth, flashmat_queue_capacity,
        flashmat_jobs_running, flashmat_workers, flashmat_captures{state},
        flashmat_model_trained{engine}.
      security: [{}]
      responses:
        '200':
          description: Metrics.
          content:
            text/plain:
              schema: {type: string}
  /:
    get:
      tags: [web]
      operationId: webRoot
      summary: Redirects to the web app (/app)
      security: [{}]
      responses:
        '302':
          description: To /app.
          headers:
            Location: {schema: {type: string}}
  /app:
    get:
      tags: [web]
      operationId: webApp
      summary: The web app's page (capture, gallery, material with the relighting viewer)
      description: |
        One page for phones and desktops; its views are addressed by the URL fragment
        (`#/capture`, `#/gallery`, `#/captures/{id}`). It calls this API with the key the
        user gives it (kept in the browser's storage, sent only as a Bearer header).
      security: [{}]
      responses:
        '200':
          description: HTML.
          content:
            text/html:
              schema: {type: string}
        '304': {$ref: '#/components/responses/NotModified'}
  /app/{file}:
    get:
      tags: [web]
      operationId: webAsset
      summary: A file of the web app (scripts, style sheet, icon), embedded in the server
      security: [{}]
      parameters:
        - name: file
          in: path
          required: true
          schema: {type: string, example: app.js}
      responses:
        '200':
          description: The file, with ETag and Cache-Control no-cache.
        '304': {$ref: '#/components/responses/NotModified'}
        '404': {$ref: '#/components/responses/Problem'}
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: An API key from `flashmat-server keys create NAME`.
  parameters:
    CaptureId:
      name: id
      in: path
      required: true
      schema: {type: string, pattern: '^cap_[a-z2-7]{26}$'}
    IfNoneMatch:
      name: If-None-Match
      in: header
      required: false
      description: An ETag from an earlier response; a match answers 304.
      schema: {type: string}
    FovDegrees:
      name: fov_degrees
      in: query
      description: Camera field of view across the photo's longer side, 1-179. Default from EXIF.
      schema: {type: number, minimum: 1, maximum: 179}
    FocalLength:
      name: focal_length_35mm
      in: query
      description: 35 mm-equivalent focal length, 1-2000; not with fov_degrees. Overrides EXIF.
      schema: {type: number, minimum: 1, maximum: 2000}
    Linear:
      name: linear
      in: query
      description: The photo holds linear values (skip the sRGB decode).
      schema: {type: boolean, default: false}
    Resolution:
      name: resolution
      in: query
      description: >-
        Side of the maps; a multiple of 256 up to the server's limit (2048 by default). The
        network makes 256 px maps; larger ones are upsampled with the detail of the photo
        itself, so the photo's crop (the part covering the training field of view) must be
        at least this many pixels wide, else the upload is refused (image-too-small).
      schema: {type: integer, default: 256, multipleOf: 256, minimum: 256, maximum: 2048}
    Symmetries:
      name: symmetries
      in: query
      description: >-
        Forward passes averaged over turned and mirrored copies of the photo: 1, 2, 4 or 8.
        More passes give slightly better maps and take that many times the network time.
        Default: the server's setting (2 unless flashmat-server --symmetries says otherwise).
      schema: {type: integer, enum: [1, 2, 4, 8]}
    Tileable:
      name: tileable
      in: query
      description: >-
        Make the maps wrap around without a seam, for a material repeated over a surface: every
        map is cross-faded with itself rolled so that opposite edges meet as neighbouring texels
        did, all maps cut at the same column and row, chosen in the middle half of the map
        where the material changes least (the blend softens a band along the edges). The tiled
        preview (renders/tiled.png) shows 2 x 2 copies.
      schema: {type: boolean, default: false}
    Refine:
      name: refine
      in: query
      description: >-
        Capture-time refinement (experimental): the most renders of the capture scene it may
        spend checking the network's maps against the photo. Only a read that looks like the
        network's failure on glossy dielectrics (a metal with a dark hole in the diffuse under
        the flash highlight) is questioned: a uniform dielectric finish (grey specular 0.04,
        one roughness searched over a log grid of up to 16 values, then golden-section steps
        of 2 renders) is tried against it and kept when the diffuse it implies is more
        uniform. 0 (the default) turns it off; otherwise 3-64. The capture's `refinement`
        says what it did.
      schema: {type: integer, default: 0, minimum: 0, maximum: 64}
    CaptureName:
      name: name
      in: query
      description: >-
        A label for people, such as the photo's file name (the web app sends it): 1-200 bytes
        of UTF-8 without control characters. Not part of the content digest, so the same photo
        with the same options under another name returns the existing capture and its name.
      schema: {type: string, minLength: 1, maxLength: 200}
  responses:
    Problem:
      description: A problem (RFC 9457).
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
    Unavailable:
      description: Queue full or shutting down; retry after `Retry-After` seconds.
      headers:
        Retry-After: {schema: {type: integer}}
      content:
        application/problem+json:
          schema: {$ref: '#/components/schemas/Problem'}
    Png:
      description: A PNG. Outputs never change; the strong ETag may be cached for good.
      headers:
        ETag: {schema: {type: string}}
      content:
        image/png:
          schema: {type: string, format: binary}
    NotModified:
      description: The ETag matched.
      headers:
        ETag: {schema: {type: string}}
  schemas:
    Problem:
      type: object
      required: [type, title, status, detail]
      properties:
        type: {type: string, format: uri, example: 'urn:flashmat:problem:not-an-image'}
        title: {type: string}
        status: {type: integer}
        detail: {type: string}
        instance: {type: string}
        request_id: {type: string}
        parameter: {type: string, description: 'The offending parameter, when there is one.'}
    Params:
      type: object
      properties:
        fov_degrees: {type: number}
        focal_length_35mm: {type: number}
        linear: {type: boolean}
        resolution: {type: integer}
        symmetries: {type: integer, description: Only when the upload asked for a count.}
        name: {type: string, description: Only when the upload gave one.}
        tileable: {type: boolean}
        refine: {type: integer}
    Refinement:
      type: object
      description: What the capture-time refinement did (present when refine was not 0).
      properties:
        budget: {type: integer, description: The refine parameter it ran with.}
        renders: {type: integer, description: 'Hypotheses rendered; 0 when the network''s read was not questioned.'}
        questioned: {type: boolean, description: 'The network''s read looked like its glossy-dielectric failure.'}
        dielectric: {type: boolean, description: 'A uniform dielectric finish replaced the network''s specular and roughness.'}
        finish_roughness: {type: number, description: 'When questioned: the roughness of the best dielectric finish tried, kept or not.'}
        network_score: {type: number, description: "When questioned: how uneven the diffuse the network's explanation implies is around the highlight (lower is flatter; the flatter explanation is kept)."}
        dielectric_score: {type: number, description: "When questioned: the same for the best dielectric finish."}
        exposure:
          type: array
          items: {type: number}
          minItems: 3
          maxItems: 3
          description: The photo over the stored maps' render under the capture flash, per channel.
        photo_error_before: {type: number, description: "Log-space L1 of the network's maps' render to the photo, clipped pixels left out."}
        photo_error_after: {type: number, description: The same for the stored maps.}
        clipped_share: {type: number}
        network_specular: {type: number, description: "The network's mean specular luminance."}
        network_hole: {type: number, description: "The network's diffuse, centre over ring around the highlight."}
        milliseconds: {type: number}
    Photo:
      type: object
      properties:
        format: {type: string, enum: [jpeg, png]}
        width: {type: integer}
        height: {type: integer}
        exif_orientation: {type: integer}
        fov_degrees: {type: number}
        fov_source: {type: string, enum: [exif, focal-length, fov, default]}
        crop_side: {type: integer}
        crop_clamped: {type: boolean}
        bytes: {type: integer}
        content_type: {type: string}
    Capture:
      type: object
      required: [id, state, created_at, updated_at, params, photo, timings_ms, links]
      properties:
        id: {type: string, pattern: '^cap_[a-z2-7]{26}$'}
        state: {type: string, enum: [queued, running, done, failed]}
        created_at: {type: string, format: date-time}
        updated_at: {type: string, format: date-time}
        started_at: {type: string, format: date-time}
        finished_at: {type: string, format: date-time}
        params: {$ref: '#/components/schemas/Params'}
        photo: {$ref: '#/components/schemas/Photo'}
        timings_ms:
          type: object
          description: Milliseconds per stage (queued, prepare, inference, decode, refine, upsample, encode, total).
          additionalProperties: {type: number}
        attempts: {type: integer, description: Worker starts; above 1 after a crash.}
        content_sha256: {type: string}
        model: {type: string}
        model_trained: {type: boolean}
        refinement: {$ref: '#/components/schemas/Refinement'}
        error: {$ref: '#/components/schemas/Problem'}
        links:
          type: object
          description: self; once done also input, normal, diffuse, roughness, specular, height, ao, zip, render, render_flash, render_raking, render_top, render_tiled, export_glb, export_mtlx, export_unreal, export_unity, export_blender.
          additionalProperties: {type: string}
    CaptureList:
      type: object
      required: [items]
      properties:
        items:
          type: array
          items: {$ref: '#/components/schemas/Capture'}
        next_cursor: {type: string}
    Readiness:
      type: object
      properties:
        ready: {type: boolean}
        model_loaded: {type: boolean}
        model_trained: {type: boolean}
        model: {type: string}
        db_writable: {type: boolean}
        accepting: {type: boolean}
        queue_depth: {type: integer}
        queue_capacity: {type: integer}
        running: {type: integer}
        workers: {type: integer}
